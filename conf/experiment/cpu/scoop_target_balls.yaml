# @package _global_
# Scoop target balls (paper 5.2, Table 2) sized for a 2-core CPU (measured: 9 minutes for two_step_sd3 with another run on the
# project's shared machine): small quality (64^2), pooled fluid features, 128-128 networks,
# K = 10 target samples, batch 128, lr 1e-3, 0.25 updates per frame, 40k frames.
#   python recipes/train.py experiment=cpu/scoop_target_balls algo=two_step_sd3 seed=0
defaults:
  - override /env: scoop_target_balls
  - override /features: pooled
env:
  quality: small
collector:
  num_envs: 8
  frames_per_batch: 400
  total_frames: 40000
  init_random_frames: 4000
network:
  hidden: [128, 128]
  activation: relu
target_samples: 10
optim:
  batch_size: 128
  lr_actor: 1.0e-3
  lr_critic: 1.0e-3
  gamma: 0.99
  tau: 0.005
  utd_ratio: 0.25
replay:
  size: 100000
  storage: memory
eval:
  every_frames: 8000
  episodes: 8
  num_envs: 8
checkpoint:
  every_frames: 8000
