# @package _global_
# The cpu/<task> settings run for 500k frames, the budget of the CPU-scale results
# (docs/results/README.md): 30-60 minutes per run on the 2-core machine with the simulator in its
# own process (collector.mode=auto -> async). Not a preset itself; see cpu_500k/<task>.
defaults:
  - /experiment/cpu/_common
collector:
  total_frames: 500000
  init_random_frames: 8000
replay:
  size: 500000                # every row of the run (no eviction)
eval:
  every_frames: 50000
  episodes: 16
  num_envs: 8
checkpoint:
  every_frames: 50000         # resume= continues from here
