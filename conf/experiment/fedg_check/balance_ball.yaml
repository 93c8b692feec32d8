# @package _global_
# balance_ball for FEDG's learning check (settings in fedg_check/_common.yaml).
#   python recipes/train.py experiment=fedg_check/balance_ball algo=two_step_sd3 fedg=on seed=0
defaults:
  - /experiment/fedg_check/_common
  - override /env: balance_ball
