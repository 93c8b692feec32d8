# @package _global_
# Scoop target balls (paper 5.2, Table 2) with the paper's hyperparameters (paper/_common.yaml); pick the method with algo=...
#   python recipes/train.py experiment=paper/scoop_target_balls algo=two_step_sd3 seed=0
defaults:
  - /experiment/paper/_common
  - override /env: scoop_target_balls
