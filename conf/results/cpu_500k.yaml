# Issue 12's CPU-scale matrix (docs/results/cpu_500k/README.md): experiment=cpu_500k/<task>, 500k
# frames per run (squeeze ~45 min, scoop ~80 min alone on the 2-core machine), 64 evaluation
# episodes per finished run. Tables 1 and 2 and Figs. 7-9 at budget=cpu share its store: a run
# kept here is theirs too.
#   python recipes/reproduce.py results=cpu_500k
#   python recipes/reproduce.py results=cpu_500k 'only=[scoop_balls:td3:1]'
name: cpu_500k
describes: "issue 12: two-step SD3, SD3 and TD3 at 500k frames on the 2D tasks"
groups:
  - tasks: [squeeze_double_walls]
    methods:
      two_step_sd3: [algo=two_step_sd3]
      td3: [algo=td3]
    seeds: [0, 1, 2]
  - tasks: [scoop_balls]
    methods:
      two_step_sd3: [algo=two_step_sd3]
      td3: [algo=td3]
      sd3: [algo=sd3]
    seeds: [0, 1, 2]
  - tasks: [squeeze_single_wall, squeeze_target_balls, scoop_target_balls]
    methods:
      two_step_sd3: [algo=two_step_sd3]
    seeds: [0]
metrics: [eval/return]
budgets:
  cpu:
    experiment: cpu_500k
    seeds: [0]
    episodes: 64
    root: outputs/cpu_500k
    kept: docs/results/cpu_500k/runs
    reports: docs/results/cpu_500k
    hours: 19
