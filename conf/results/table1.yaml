# Paper Table 1 and Fig. 3: the squeeze benchmark, four methods, no FEDG (paper 5.1).
#   python recipes/reproduce.py results=table1 budget=cpu     # 500k frames per run (shares cpu_500k's runs)
#   python recipes/reproduce.py results=table1 budget=paper   # 5M frames per run, paper quality (a GPU machine)
name: table1
describes: "Table 1 and Fig. 3: squeeze (double walls, single wall, target balls)"
groups:
  - tasks: [squeeze_double_walls, squeeze_single_wall, squeeze_target_balls]
    methods:
      two_step_sd3: [algo=two_step_sd3]
      sd3: [algo=sd3]
      td3: [algo=td3]
      sac: [algo=sac]
metrics: [eval/return]
budgets:
  cpu:
    experiment: cpu_500k
    seeds: [0]
    episodes: 64
    root: outputs/cpu_500k
    kept: docs/results/cpu_500k/runs
    reports: docs/results/paper/table1/cpu
    hours: 9                 # 12 runs of ~45 min alone (those kept in cpu_500k are not redone)
  paper:
    experiment: paper
    seeds: [0, 1, 2]
    episodes: 2000           # the paper's
    root: outputs/paper
    kept: docs/results/paper/runs
    reports: docs/results/paper/table1/paper
