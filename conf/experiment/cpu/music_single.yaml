# @package _global_
# Music player, one ball (paper 5.5) sized for a 2-core CPU: quality small (40x24x16 grid), episodes of up to
# 1500 steps of 4 ms; settings in cpu/_common.yaml. The paper trains it with FEDG (fedg=on).
#   python recipes/train.py experiment=cpu/music_single algo=two_step_sd3 fedg=on seed=0
defaults:
  - /experiment/cpu/_common
  - override /env: music_single
eval:
  every_frames: 20000
checkpoint:
  every_frames: 20000
