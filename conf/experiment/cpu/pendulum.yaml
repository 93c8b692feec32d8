# @package _global_
# Learning check on Pendulum-v1 in about a minute per algo on one CPU core (tests/test_training_slow.py):
# 4000 frames, 1000 random, one update per frame, 64x64 MLPs.
#   python recipes/train.py experiment=cpu/pendulum algo=two_step_sd3|sd3|td3
defaults:
  - override /env: pendulum
  - override /features: none
collector:
  num_envs: 1
  frames_per_batch: 200
  total_frames: 4000
  init_random_frames: 1000
network:
  hidden: [64, 64]
target_samples: 10
optim:
  batch_size: 128
  lr_actor: 1.0e-3
  lr_critic: 1.0e-3
  utd_ratio: 1.0
replay:
  size: 4000
eval:
  every_frames: 1000
  episodes: 5
  num_envs: 1
checkpoint:
  every_frames: 2000
