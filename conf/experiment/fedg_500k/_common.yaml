# @package _global_
# FEDG's learning check at 500k frames (issue 15 item 5): the fedg_check settings (the cpu/<task>
# ones: small quality, pooled features, 128-128 networks, K = 10, batch 128, 0.25 updates per frame)
# five times longer, because at 100k frames no run on transport_x or music_single has learned to
# hold the ball yet (docs/results/transport_fedg/, docs/results/music_fedg/). On the 2-core machine
# with collector=ray: ~45 min without FEDG (transport_x, seed 0: 2 716 s of training), ~2 h with it
# (transport_x, seed 0: 7 670 s, beside a one-thread job; not yet measured alone). Not a preset
# itself; see fedg_500k/<task>.
defaults:
  - /experiment/fedg_check/_common
collector:
  total_frames: 500000
replay:
  size: 500000                # every row of the run (no eviction)
eval:
  every_frames: 50000         # 8 episodes
checkpoint:
  every_frames: 50000         # resume= continues from here
