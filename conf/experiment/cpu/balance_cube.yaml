# @package _global_
# Balance cube (paper 5.3) sized for a 2-core CPU: quality small (40x24x16 grid), episodes of up to
# 1000 steps of 4 ms; settings in cpu/_common.yaml. The paper trains balance with FEDG (fedg=on).
#   python recipes/train.py experiment=cpu/balance_cube algo=two_step_sd3 fedg=on seed=0
defaults:
  - /experiment/cpu/_common
  - override /env: balance_cube
eval:
  every_frames: 20000   # 8 episodes of up to 1000 steps
checkpoint:
  every_frames: 20000
