# @package _global_
# balance_double_ball for FEDG's learning check (settings in fedg_check/_common.yaml).
#   python recipes/train.py experiment=fedg_check/balance_double_ball algo=two_step_sd3 fedg=on seed=0
defaults:
  - /experiment/fedg_check/_common
  - override /env: balance_double_ball
collector:
  total_frames: 100000        # seed 0 ran 100k frames to finish within a session; seeds match it
replay:
  size: 100000
