# @package _global_
# Settings shared by the cpu/<task> presets of the 2D benchmark tasks (not a preset itself): small
# quality (64^2), pooled fluid features, 128-128 networks, K = 10 target samples, batch 128, lr
# 1e-3, 0.25 updates per frame, 4k random then 40k frames in all, evaluation on 8 episodes.
defaults:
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
