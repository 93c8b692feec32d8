# @package _global_
# squeeze_single_wall at the CPU-results budget (500k frames; settings in cpu_500k/_common.yaml, cpu/_common.yaml).
#   python recipes/train.py experiment=cpu_500k/squeeze_single_wall algo=two_step_sd3 seed=0
defaults:
  - /experiment/cpu_500k/_common
  - override /env: squeeze_single_wall
