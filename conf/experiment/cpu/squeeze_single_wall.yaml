# @package _global_
# Squeeze with a single wall (paper 5.1, Table 1) sized for a 2-core CPU (measured: 6.5 minutes for
# two_step_sd3 with another run on the project's shared machine); settings in cpu/_common.yaml.
#   python recipes/train.py experiment=cpu/squeeze_single_wall algo=two_step_sd3 seed=0
defaults:
  - /experiment/cpu/_common
  - override /env: squeeze_single_wall
eval:
  every_frames: 10000   # episodes of 300-500 steps
checkpoint:
  every_frames: 10000
