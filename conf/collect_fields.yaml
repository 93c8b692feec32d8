# Roll out random and scripted policies on one env and store its velocity fields for encoder
# training (fsc_torchrl.features.collection). Resumable: rerunning continues after the last
# complete round in out_dir.
#   python recipes/collect_fields.py env=scoop_balls env.quality=small episodes=24
defaults:
  - env: scoop_balls   # config group conf/env/: one of fsc_torchrl.envs.ENVS (env.quality=small|paper)
  - override hydra/job_logging: stdout
  - _self_

num_envs: 4              # envs simulated together; one round = one episode per env
episodes: 16             # episodes in total (rounded up to whole rounds)
steps_per_episode: null  # control steps per episode; null: the env's max_steps
frame_every: 2           # keep one field every this many control steps
policy_weights:          # chance of each policy per episode
  heuristic: 0.5         # the family's scripted policy + Gaussian noise
  random: 0.5            # uniform actions, each held for random_hold_steps
heuristic_noise: 0.3     # std of the noise on heuristic actions (actions in [-1, 1])
random_hold_steps: 4
val_fraction: 0.2        # episodes held out for validation (fixed by the seed)
seed: 0
out_dir: outputs/fields/${hydra:runtime.choices.env}_${env.quality}
progress: true           # tqdm progress bar
arch: cpu                # Taichi backend: cpu | cuda | gpu | auto
threads: null            # CPU threads; null: all cores available
fast_compile: false      # shorter Taichi compiles, slower kernels (tests, short runs)

hydra:
  run:
    dir: .   # Hydra creates this folder even with no output_subdir; every output goes to its own option
  output_subdir: null
  job:
    chdir: false
