env:
  task: balance
  quality: small
  shape: ball
  n_bodies: 2
  max_steps: 1000
  spawn:
  - - 0.75
    - 0.75
    - 0.32
  - - 0.95
    - 0.73
    - 0.32
  spawn_jitter: 0.02
  targets:
  - - 0.75
    - 0.55
    - 0.32
  - - 0.95
    - 0.55
    - 0.32
  weights:
  - 0.25
  - 0.15
  - 2.5
  position_sharpness: 30.0
  velocity_sharpness: 1.0
  bounds:
  - - 0.6
    - 0.25
    - 0.12
  - - 1.1
    - 0.85
    - 0.52
  subgoal_radius: 0.05
  subgoal_reward: 0.4
  accel_scales:
  - 1600.0
  - 400.0
  - 2000.0
  max_rates:
  - 20.0
  - 5.0
  - 25.0
  spout_x_range:
  - 0.55
  - 1.15
  spout_z_range:
  - 0.14
  - 0.5
  angle_range:
  - 1.0
  - 2.2
  initial_outflux: 0.0
  ball_density: 4.0
  rigid_coupling: shared
algo:
  name: two_step_sd3
  family: deterministic
  policy_delay: 1
  beta: 10.0
  policy_noise: 0.2
  noise_clip: 0.5
  pretanh_penalty: 0.1
  pretanh_limit: 2.6467
  bc_weight: 0.0
  bc_q_filter: true
  importance_sampling: false
  loss_function: l2
  num_steps: 2
  operator: max
exploration:
  kind: pink
  sigma: 0.1
  beta: 1.0
fedg:
  enabled: true
  guide_prob: 0.7
  num_bits: 1
  ratio:
  - 1.0
  - 1.0
  batch_per_buffer: false
  subgoal_atol: null
  subgoal_terminates: false
features:
  kind: pooled
  grid: 4
  scale: 0.1
  concat: true
  drop_field: false
logger:
  backend: csv
collector:
  backend: local
  mode: auto
  num_envs: 8
  frames_per_batch: 400
  total_frames: 100000
  init_random_frames: 8000
  init_policy: random
  init_noise: 0.3
env_name: balance_double_ball
seed: 0
run_dir: outputs/balance_fedg/balance_double_ball/fedg_p0.7/seed0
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
residual:
  base: none
  scale: 0.2
target_samples: 10
optim:
  batch_size: 128
  lr_actor: 0.001
  lr_critic: 0.001
  gamma: 0.99
  tau: 0.005
  utd_ratio: 0.25
  learning_starts: 8000
  max_grad_norm: null
  reward_scale: 1.0
replay:
  size: 100000
  storage: memory
  scratch_dir: null
eval:
  every_frames: 25000
  episodes: 8
  num_envs: 8
checkpoint:
  every_frames: 25000
  keep: 2
  checksum: true
plot: true
choices:
  env: balance_double_ball
  algo: two_step_sd3
  exploration: pink
  fedg: 'on'
  features: pooled
  logger: csv
  collector: local
  experiment: fedg_check/balance_double_ball
