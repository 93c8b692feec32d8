# Residual control on scoop_target_balls (issue 12 item 6; fsc_torchrl/envs/residual.py): two-step
# SD3 learns a correction of the task's scripted controller (residual.base=heuristic, the env acts
# with clip(h(s) + 0.3 a, -1, 1)) where, learning the whole action, it scooped nothing in 500k
# frames (results=cpu_500k). cpu_500k's settings but 200k frames, Ray with 2 workers; every run
# evaluated on 64 and on 256 episodes; see docs/results/residual_control/README.md.
#   python recipes/reproduce.py results=residual_control
#   python recipes/reproduce.py results=residual_control 'only=[scoop_target_balls:residual:1]'
name: residual_control
describes: "issue 12: two-step SD3 as a residual of the scripted controller on scoop_target_balls"
groups:
  - tasks: [scoop_target_balls]
    methods:
      residual: [algo=two_step_sd3, residual.base=heuristic, residual.scale=0.3, collector=ray,
                 collector.total_frames=200000]
    seeds: [0, 1, 2]
metrics: [eval/return, eval/metrics/good_in_spoon, eval/metrics/bad_in_spoon]
evaluations:
  evaluation: {}
  evaluation_256:
    episodes: 256
    title: 256 episodes
compare_on: evaluation_256    # the task's baselines are on 256 episodes too (fsc_torchrl/training/baselines.json)
budgets:
  cpu:
    experiment: cpu_500k
    seeds: [0]
    episodes: 64
    root: outputs/residual_control
    kept: docs/results/residual_control/runs
    reports: docs/results/residual_control
    hours: 2
