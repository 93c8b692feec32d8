env:
  task: gym
  gym_id: Pendulum-v1
  max_steps: 200
algo:
  name: trpo
  family: on_policy
  max_kl: 0.01
  cg_iters: 10
  cg_damping: 0.1
  backtrack_coeff: 0.8
  max_backtracks: 10
  gae_lambda: 0.95
  critic_epochs: 5
  minibatch_size: 64
  critic_coeff: 1.0
  loss_critic_type: l2
  normalize_advantage: true
  max_grad_norm: 0.5
exploration:
  kind: policy
fedg:
  enabled: false
features:
  kind: none
logger:
  backend: csv
env_name: pendulum
seed: 0
run_dir: outputs/pendulum_onpolicy/trpo/seed0
resume: null
device: cpu
arch: cpu
threads: null
torch_threads: 1
fast_compile: false
progress_bar: false
collector:
  mode: auto
  num_envs: 4
  frames_per_batch: 4096
  total_frames: 102400
  init_random_frames: 0
network:
  hidden:
  - 64
  - 64
  activation: relu
  critic_layer_norm: false
  obs_norm: false
target_samples: 10
optim:
  batch_size: 128
  lr_actor: 0.001
  lr_critic: 0.001
  gamma: 0.9
  tau: 0.005
  utd_ratio: 0.25
  learning_starts: 0
  max_grad_norm: null
  reward_scale: 1.0
replay:
  size: 100000
  storage: memory
  scratch_dir: null
eval:
  every_frames: 20480
  episodes: 5
  num_envs: 1
checkpoint:
  every_frames: 40960
  keep: 2
  checksum: true
plot: true
choices:
  env: pendulum
  algo: trpo
  exploration: policy
  fedg: 'off'
  features: none
  logger: csv
  experiment: cpu/pendulum_on_policy
