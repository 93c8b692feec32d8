# Measure the untrained baselines (uniform random actions, the task's scripted heuristic) that
# training runs draw beside their learning curves, and store them in
# fsc_torchrl/training/baselines.json (merged: other entries are kept):
#   python recipes/baselines.py                                   # every task, small quality
#   python recipes/baselines.py 'envs=[scoop_balls]' 'qualities=[paper]' episodes=64
defaults:
  - override hydra/job_logging: stdout
  - _self_

envs: [scoop_balls, scoop_target_balls, squeeze_double_walls, squeeze_single_wall, squeeze_target_balls,
       balance_ball, balance_double_ball, balance_cube, balance_cross, balance_octahedron,
       transport_x, transport_3d, music_single, music_double]
qualities: [small]
policies: [random, heuristic]
episodes: 64          # per (env, quality, policy)
num_envs: 8           # envs simulated together (episodes run in rounds of num_envs)
seed: 12345           # recipes/evaluate.py's default: the same initial states as its evaluations
threads: null         # Taichi CPU threads; null: all cores
out: null             # JSON to merge into; null: the shipped fsc_torchrl/training/baselines.json

hydra:
  run:
    dir: .   # Hydra creates this folder even with no output_subdir; every output goes to its own option
  output_subdir: null
  job:
    chdir: false
