# @package _global_
# transport_x for FEDG's learning check at 500k frames (issue 15; settings in fedg_500k/_common.yaml).
#   python recipes/train.py experiment=fedg_500k/transport_x algo=two_step_sd3 fedg=on seed=0 collector=ray
defaults:
  - /experiment/fedg_500k/_common
  - override /env: transport_x
