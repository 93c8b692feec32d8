env:
  task: music
  quality: small
  shape: ball
  spawn_jitter: 0.02
  position_sharpness: 30.0
  velocity_sharpness: 1.0
  accel_scales:
  - 1600.0
  - 400.0
  - 2000.0
  max_rates:
  - 20.0
  - 5.0
  - 25.0
  spout_z_range:
  - 0.14
  - 0.5
  angle_range:
  - 1.0
  - 2.2
  initial_outflux: 0.0
  ball_density: 4.0
  rigid_coupling: shared
  n_bodies: 1
  max_steps: 1500
  spawn:
  - - 0.65
    - 0.6
    - 0.32
  spout_starts:
  - - 0.65
    - 0.08
    - 0.32
  bounds:
  - - 0.4
    - 0.25
    - 0.12
  - - 1.3
    - 0.9
    - 0.52
  spout_x_range:
  - 0.4
  - 1.3
  keyboard_x_range:
  - 0.45
  - 1.25
  key_plane: 0.8
  contact_tolerance: 0.015
  script: random
  first_note: 150
  note_interval:
  - 100
  - 150
  hit_window: 50
  hit_weights:
  - 5.0
  - 0.05
  - 1.0
  - 0.005
  bound_penalty: 10.0
  guide_window: 60
  guide_height: 0.55
  guide_weights:
  - 0.25
  - 0.15
  - 1.0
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
  guide_prob: 0.3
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
  backend: ray
  mode: auto
  num_envs: 8
  frames_per_batch: 400
  total_frames: 500000
  init_random_frames: 8000
  init_policy: random
  init_noise: 0.3
  workers: 2
  cpus_per_worker: 1
  worker_memory_gb: 2.0
  address: null
  worker_logs: false
env_name: music_single
seed: 0
run_dir: outputs/music_fedg_500k/music_single/fedg_on/seed0
resume: outputs/music_fedg_500k/music_single/fedg_on/seed0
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
  size: 500000
  storage: memory
  scratch_dir: null
eval:
  every_frames: 50000
  episodes: 8
  num_envs: 8
checkpoint:
  every_frames: 50000
  keep: 2
  checksum: true
plot: true
choices:
  env: music_single
  algo: two_step_sd3
  exploration: pink
  fedg: 'on'
  features: pooled
  logger: csv
  collector: ray
  experiment: fedg_500k/music_single
