# @package _global_
# FEDG's learning check at CPU scale (issue 14, docs/results/balance_fedg/): the cpu/<task>
# settings (small quality, pooled features, 128-128 networks, K = 10, batch 128, 0.25 updates per
# frame) for 150k frames (balance_double_ball: 100k), with or without FEDG (fedg=on|off on the
# command line). Not a preset itself; see fedg_check/<task>.
defaults:
  - /experiment/cpu/_common
collector:
  total_frames: 150000
  init_random_frames: 8000
replay:
  size: 150000                # every row of the run (no eviction)
eval:
  every_frames: 25000         # 8 episodes of up to 1000 steps
  episodes: 8
checkpoint:
  every_frames: 25000         # resume= continues from here
