# @package _global_
# Scoop balls (paper 5.2, Table 2) sized for a 2-core CPU (measured: 6-14 minutes for two_step_sd3 with
# another run on the project's shared machine); settings in cpu/_common.yaml.
#   python recipes/train.py experiment=cpu/scoop_balls algo=two_step_sd3 seed=0
defaults:
  - /experiment/cpu/_common
  - override /env: scoop_balls
