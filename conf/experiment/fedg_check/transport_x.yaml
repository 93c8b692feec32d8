# @package _global_
# transport_x for FEDG's learning check (issue 15; settings in fedg_check/_common.yaml), 100k frames.
#   python recipes/train.py experiment=fedg_check/transport_x algo=two_step_sd3 fedg=on seed=0
defaults:
  - /experiment/fedg_check/_common
  - override /env: transport_x
collector:
  total_frames: 100000
replay:
  size: 100000
