# @package _global_
# The paper's hyperparameters (reference notes C.1-C.4), shared by the paper/<task> presets (not a
# preset itself): 400-300 ReLU actors and critics, batch 256, Adam lr 3e-4, gamma 0.99, tau 0.005,
# K = 50 target samples, one update per frame, 5M transitions, paper quality (128^2) with the
# pretrained-encoder fluid features, 10 evaluation episodes. FEDG stays off as in the paper's 2D results.
defaults:
  - override /features: encoder
env:
  quality: paper
collector:
  num_envs: 8
  frames_per_batch: 1000
  total_frames: 5000000
  init_random_frames: 80000   # uniform warm-up: the authors' start_timesteps (reference notes C)
network:
  hidden: [400, 300]
  activation: relu
algo:
  pretanh_penalty: 0.0       # the paper's actor loss (no pre-tanh penalty; the cpu presets use 0.01)
target_samples: 50
optim:
  batch_size: 256
  lr_actor: 3.0e-4
  lr_critic: 3.0e-4
  gamma: 0.99
  tau: 0.005
  utd_ratio: 1.0
replay:
  size: 1000000              # as the authors' buffers
  storage: disk              # LazyMemmapStorage under <run_dir>/replay
eval:
  every_frames: 25000
  episodes: 10
  num_envs: 10
checkpoint:
  every_frames: 100000
