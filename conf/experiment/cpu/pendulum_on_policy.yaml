# @package _global_
# The on-policy learning check on Pendulum-v1 (algo=ppo | ppo_tdlambda | trpo; issue 16): 102k
# frames in batches of 4 x 1024 (the rl-baselines3-zoo PPO settings for Pendulum: gamma 0.9,
# lr 1e-3, 10 epochs of 64-row minibatches), 64x64 MLPs, one torch thread.
#   python recipes/train.py experiment=cpu/pendulum_on_policy algo=ppo seed=0
defaults:
  - override /env: pendulum
  - override /features: none
collector:
  num_envs: 4
  frames_per_batch: 4096
  total_frames: 102400         # 25 batches
  init_random_frames: 0
network:
  hidden: [64, 64]
optim:
  lr_actor: 1.0e-3
  lr_critic: 1.0e-3
  gamma: 0.9
eval:
  every_frames: 20480
  episodes: 5
  num_envs: 1
checkpoint:
  every_frames: 40960
