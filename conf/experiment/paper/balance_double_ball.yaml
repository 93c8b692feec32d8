# @package _global_
# Balance double ball (paper 5.3) with the paper's hyperparameters (paper/_common.yaml) and FEDG (guide
# probability 0.3) for 2M frames, the authors' run_balance.sh; pick the method with algo=...
# Features: pooled (paper/_common's features=encoder: the balance encoder ships at small quality only).
#   python recipes/train.py experiment=paper/balance_double_ball algo=two_step_sd3 seed=0
defaults:
  - /experiment/paper/_common
  - override /env: balance_double_ball
  - override /features: pooled
  - override /fedg: "on"
collector:
  total_frames: 2000000
