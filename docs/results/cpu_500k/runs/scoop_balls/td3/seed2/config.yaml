env:
  task: scoop
  quality: small
  resolution: null
  target_balls: false
  max_steps: 150
  rigid_coupling: shared
  goal:
  - 0.4
  - 0.8
  weights:
  - 2.0
  - 0.25
  - 0.25
  min_balls_for_rest: 2
  rigid_balls: true
  ball_density: 1.8
  slab_speed: 2.0
algo:
  name: td3
  family: deterministic
  policy_delay: 2
  policy_noise: 0.2
  noise_clip: 0.5
  pretanh_penalty: 0.1
  pretanh_limit: 2.6467
  bc_weight: 0.0
  bc_q_filter: true
  loss_function: l2
  num_steps: 1
exploration:
  kind: pink
  sigma: 0.1
  beta: 1.0
fedg:
  enabled: false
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
env_name: scoop_balls
seed: 2
run_dir: outputs/cpu_500k/scoop_balls/td3/seed2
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
  size: 500000
  storage: memory
  scratch_dir: null
eval:
  every_frames: 50000
  episodes: 16
  num_envs: 8
checkpoint:
  every_frames: 50000
  keep: 2
  checksum: true
plot: true
choices:
  env: scoop_balls
  algo: td3
  exploration: pink
  fedg: 'off'
  features: pooled
  logger: csv
  collector: ray
  experiment: cpu_500k/scoop_balls
