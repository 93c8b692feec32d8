# Train a controller on one benchmark task:
#   python recipes/train.py                                   # the paper's method on squeeze_double_walls (small, CPU, ~5 minutes)
#   python recipes/train.py experiment=cpu/scoop_balls seed=1 # a longer CPU run (about 15 minutes)
#   python recipes/train.py env=pendulum algo=td3 experiment=cpu/pendulum
#   python recipes/train.py resume=outputs/train/scoop_balls/two_step_sd3/<timestamp>
# Everything of a run goes to run_dir: config.yaml, logs/ (CSV), checkpoints/, summary.json,
# learning_curve.png. Groups: env, algo, exploration, fedg, features, logger, collector, experiment.
defaults:
  - env: squeeze_double_walls # conf/env/: a fsc_torchrl.envs.ENVS task, or pendulum (gym sanity task)
  - algo: two_step_sd3        # td3 | sd3 | two_step_sd3 | n_step_sd3 | 2sd3 | sac | ppo | trpo
  - exploration: auto         # auto (pink; sac/ppo: their policy's samples) | pink | white | ou (deterministic actors)
  - fedg: "off"              # "off" | on (needs the env's subgoal_reward); quoted: YAML reads a bare off as false
  - features: auto            # auto (pooled; none without a fluid field) | none | pooled | encoder
  - logger: csv               # csv | wandb | tensorboard (CSV files are always written)
  - collector: local          # local (this machine: sync | async) | ray (simulator workers on Ray, conf/collector/ray.yaml)
  - _self_
  - experiment: null          # presets: paper/<task>, cpu/<task>
  - override hydra/job_logging: stdout

env_name: ${hydra:runtime.choices.env}
seed: 0
run_dir: outputs/train/${env_name}/${algo.name}/${now:%Y-%m-%d_%H-%M-%S}
resume: null                  # a run_dir to continue (same frame count, same replay contents)

device: cpu                   # networks and replay storage
arch: cpu                     # Taichi backend: cpu | cuda | gpu | auto
threads: null                 # Taichi CPU threads of the simulator; null: all cores (async: those the learner leaves)
torch_threads: 1              # torch intra-op threads; 1: on a shared CPU, OpenMP spinning made 2 threads ~20x slower
fast_compile: false           # shorter Taichi compiles, slower kernels (tests)
progress_bar: true            # tqdm bar with frames, fps and latest returns

network:
  hidden: [128, 128]          # hidden layers of actors and critics (paper: [400, 300])
  activation: relu            # relu | tanh | elu
  critic_layer_norm: false    # LayerNorm in the critics' hidden layers
  obs_norm: false             # normalise observations in every network by mean/std of the warm-up frames (frozen, in checkpoints)

residual:                     # residual control (fsc_torchrl.envs.residual): the env acts with clip(h(s) + scale * action)
  base: none                  # none | heuristic: h is the task's scripted controller, the policy learns a correction
  scale: 0.2                  # action units (the box is [-1, 1]); used with base=heuristic

target_samples: 10            # K, next actions sampled per state by the SD3-family targets (paper: 50)

optim:
  batch_size: 128             # rows per update (paper: 256); the SD3 twins (actors and critics) all
                              # learn from this one batch, where the authors draw one batch per twin
  lr_actor: 1.0e-3            # paper: 3e-4
  lr_critic: 1.0e-3
  gamma: 0.99
  tau: 0.005                  # soft target update rate
  utd_ratio: 0.25             # gradient updates per collected frame (paper: 1); they run in bursts,
                              # utd_ratio x collector.frames_per_batch after each collector batch
                              # (the authors: one update after every env step)
  learning_starts: ${collector.init_random_frames}  # frames before the first update
  max_grad_norm: null         # clip gradients to this norm (null: no clipping)
  reward_scale: 1.0           # the losses (and their q/ logs) see rewards x this; returns and eval Q estimates stay in env units

replay:
  size: 100000                # rows kept (FIFO)
  storage: memory             # memory (LazyTensorStorage) | disk (LazyMemmapStorage, for large runs)
  scratch_dir: null           # disk: where the memmap files live; null: <run_dir>/replay

eval:
  every_frames: 10000         # deterministic evaluation every this many frames (and at the end)
  episodes: 8                 # episodes per evaluation
  num_envs: 8                 # envs of the separate eval env (episodes run in rounds of num_envs)

checkpoint:
  every_frames: 10000         # also on SIGINT/SIGTERM and at the end
  keep: 2                     # newest checkpoints kept
  checksum: true              # sha256 of every file (false: sizes only)

plot: true                    # learning_curve.png in run_dir at the end

hydra:
  run:
    dir: .   # Hydra creates this folder even with no output_subdir; every output goes to its own option
  output_subdir: null
  job:
    chdir: false
