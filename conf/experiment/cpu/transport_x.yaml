# @package _global_
# Transport in X (paper 5.4) sized for a 2-core CPU: quality small (40x24x16 grid), episodes of up to
# 1000 steps of 4 ms; settings in cpu/_common.yaml. The paper trains it with FEDG (fedg=on).
#   python recipes/train.py experiment=cpu/transport_x algo=two_step_sd3 fedg=on seed=0
defaults:
  - /experiment/cpu/_common
  - override /env: transport_x
eval:
  every_frames: 20000
checkpoint:
  every_frames: 20000
