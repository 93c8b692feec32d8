# @package _global_
# Squeeze target balls (paper 5.1, Table 1) sized for a 2-core CPU (not timed; its squeeze siblings
# take about 6 minutes); settings in cpu/_common.yaml.
#   python recipes/train.py experiment=cpu/squeeze_target_balls algo=two_step_sd3 seed=0
defaults:
  - /experiment/cpu/_common
  - override /env: squeeze_target_balls
eval:
  every_frames: 10000   # episodes of 300-500 steps
checkpoint:
  every_frames: 10000
