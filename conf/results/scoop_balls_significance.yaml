# Issue 12's scoop_balls target (the paper's method >= 3 s.e. above random actions): the runs of
# results=cpu_500k (the same store: nothing is trained twice) evaluated again on 256 episodes per
# seed, against baselines measured on 512 episodes each (fsc_torchrl/training/baselines.json:
# `python recipes/baselines.py 'envs=[scoop_balls]' episodes=512`). Why: one scoop_balls episode
# scores 0, 1 or 2 balls, so the per-episode std is ~140 and 64 episodes cannot resolve a gap of
# ~30 (s.e. ~17 for random actions alone). The 64-episode main evaluation stays in the report.
#   python recipes/reproduce.py results=scoop_balls_significance 'only=[scoop_balls:two_step_sd3:0,scoop_balls:two_step_sd3:1]'
#   python recipes/reproduce.py results=scoop_balls_significance report_only=true
name: scoop_balls_significance
describes: "issue 12: scoop_balls against random actions on 256 episodes per seed"
groups:
  - tasks: [scoop_balls]
    methods:
      two_step_sd3: [algo=two_step_sd3]
      td3: [algo=td3]
      sd3: [algo=sd3]
metrics: [eval/return]
evaluations:
  evaluation: {}
  evaluation_256:
    episodes: 256
    title: 256 episodes
compare_on: evaluation_256
budgets:
  cpu:
    experiment: cpu_500k
    seeds: [0, 1, 2]
    episodes: 64
    root: outputs/cpu_500k
    kept: docs/results/cpu_500k/runs
    reports: docs/results/cpu_500k/scoop_balls_significance
    hours: 12
