# @package _global_
# Squeeze with a single wall (paper 5.1, Table 1) with the paper's hyperparameters (paper/_common.yaml); pick the method with algo=...
#   python recipes/train.py experiment=paper/squeeze_single_wall algo=two_step_sd3 seed=0
defaults:
  - /experiment/paper/_common
  - override /env: squeeze_single_wall
