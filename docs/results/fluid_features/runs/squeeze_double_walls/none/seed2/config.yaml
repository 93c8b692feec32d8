env:
  task: squeeze
  quality: small
  resolution: null
  single_wall: false
  target_balls: false
  n_balls: 5
  max_steps: 300
  rigid_coupling: shared
  accel_scale: 30.0
  max_speed: 1.5
  left_wall_limits:
  - 0.06
  - 0.34
  right_wall_limits:
  - 0.66
  - 0.94
  fluid_depth: 0.16
  net_center: 0.5
  net_width: 0.24
  net_height: 0.28
  net_thickness: 0.012
  ball_radius: 0.022
  ball_density: 1.2
  observe_in_net: false
algo:
  name: two_step_sd3
  family: deterministic
  policy_delay: 1
  beta: 10.0
  policy_noise: 0.2
  noise_clip: 0.5
  pretanh_penalty: 0.1
  pretanh_limit: 2.6467
  importance_sampling: false
  loss_function: l2
  num_steps: 2
  operator: max
exploration:
  kind: pink
  sigma: 0.1
  beta: 1.0
fedg:
  enabled: false
features:
  kind: none
logger:
  backend: csv
collector:
  backend: local
  mode: auto
  num_envs: 8
  frames_per_batch: 400
  total_frames: 40000
  init_random_frames: 4000
env_name: squeeze_double_walls
seed: 2
run_dir: outputs/fluid_features/squeeze_double_walls/none/seed2
resume: null
device: cpu
arch: cpu
threads: null
torch_threads: 1
fast_compile: false
progress_bar: false
network:
  hidden:
  - 128
  - 128
  activation: relu
  critic_layer_norm: false
  obs_norm: false
target_samples: 10
optim:
  batch_size: 128
  lr_actor: 0.001
  lr_critic: 0.001
  gamma: 0.99
  tau: 0.005
  utd_ratio: 0.25
  learning_starts: 4000
  max_grad_norm: null
  reward_scale: 1.0
replay:
  size: 100000
  storage: memory
  scratch_dir: null
eval:
  every_frames: 10000
  episodes: 8
  num_envs: 8
checkpoint:
  every_frames: 10000
  keep: 2
  checksum: true
plot: true
choices:
  env: squeeze_double_walls
  algo: two_step_sd3
  exploration: pink
  fedg: 'off'
  features: none
  logger: csv
  collector: local
  experiment: cpu/squeeze_double_walls
