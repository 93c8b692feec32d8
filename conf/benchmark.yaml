# Simulator throughput benchmark: python recipes/benchmark.py scene=paper2d num_envs=8 steps=50 out=bench.json
# Env throughput (observations, rewards and resets included):
#   python recipes/benchmark.py env=scoop_balls quality=paper num_envs=1 steps=50 out=bench.json
# One training update against the same math in plain PyTorch (no simulator; this mode reads its
# own arguments update=, experiment=, updates=, seed=, out= and none of the keys below):
#   python recipes/benchmark.py update=two_step_sd3 experiment=cpu/scoop_balls updates=100 out=update.json
defaults:
  - env: null           # config group conf/env/: env=scoop_balls times that env instead of a scene
  - _self_
  - override hydra/job_logging: stdout  # log to the console only: no benchmark.log file

scene: paper2d        # one of fsc_torchrl.sim.scenes.SCENES: paper2d, paper3d, small2d
num_envs: 1           # envs simulated together in one solver
steps: 50             # timed control steps (each = all substeps of the scene)
warmup_steps: null    # untimed steps after the compile step; null: automatic (scenes with a spout:
                      # until the active fluid count stops growing; others: 3)
max_warmup_steps: 400 # cap on the automatic warm-up
out: null             # optional JSON path (relative to the current directory)
arch: cpu             # cpu | cuda | gpu | auto
threads: null         # CPU worker threads; null: all cores available to the process
schedule: auto        # auto | env_parallel | private_grids | particle_parallel (fsc_torchrl.sim.SolverConfig)
recycle: true         # scenes with a spout: fluid leaving the fluid region returns to the pool; false: none
                      # leaves, the pool empties and every pool particle is simulated (the full load)
seed: 0               # initial states and spoon actions
policy: random        # env benchmark: random | heuristic (the task's scripted controller; on balance
                      # it keeps the body up, so the spout's fluid stays in flight)
quality: null         # scene: resolution factor (null: the scene's own); env: paper | small (null: the env config's)
fast_compile: false   # Taichi without advanced optimisations (faster compile, slower kernels; tests)

hydra:
  run:
    dir: .   # Hydra creates this folder even with no output_subdir; every output goes to its own option
  output_subdir: null # no .hydra/ config dump
  job:
    chdir: false      # keep the caller's working directory (relative `out` paths)
