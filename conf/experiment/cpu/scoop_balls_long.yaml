# @package _global_
# The cpu/scoop_balls preset run 5x longer (200k frames, about an hour on one core of the 2-core
# machine): the CPU-scale learning curve of one method, evaluated on 16 episodes every 20k frames.
#   python recipes/train.py experiment=cpu/scoop_balls_long algo=two_step_sd3 seed=0 threads=1
defaults:
  - /experiment/cpu/scoop_balls
collector:
  total_frames: 200000
eval:
  every_frames: 20000
  episodes: 16
checkpoint:
  every_frames: 20000
