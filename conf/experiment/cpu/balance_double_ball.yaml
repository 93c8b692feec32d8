# @package _global_
# Balance double ball (paper 5.3) sized for a 2-core CPU: quality small (40x24x16 grid), episodes of up to
# 1000 steps of 4 ms; settings in cpu/_common.yaml. The paper trains balance with FEDG (fedg=on).
#   python recipes/train.py experiment=cpu/balance_double_ball algo=two_step_sd3 fedg=on seed=0
defaults:
  - /experiment/cpu/_common
  - override /env: balance_double_ball
eval:
  every_frames: 20000   # 8 episodes of up to 1000 steps
checkpoint:
  every_frames: 20000
