# Paper Table 2 and Figs. 5 (convergence) and 6 (estimation bias, eval/q_bias): the scoop
# benchmark, the paper's seven methods of Table 2 and the multi-step baselines of Fig. 5, no FEDG.
#   python recipes/reproduce.py results=table2 budget=cpu
#   python recipes/reproduce.py results=table2 budget=paper
name: table2
describes: "Table 2 and Figs. 5-6: scoop (balls, target balls)"
groups:
  - tasks: [scoop_balls, scoop_target_balls]
    methods:
      two_step_sd3: [algo=two_step_sd3]
      sd3: [algo=sd3]
      2sd3: [algo=2sd3]
      td3: [algo=td3]
      sac: [algo=sac]
      ppo: [algo=ppo]
      trpo: [algo=trpo]
      ppo_tdlambda: [algo=ppo_tdlambda]
      sac_retrace: [algo=sac_retrace]
metrics: [eval/return, eval/q_bias]
budgets:
  cpu:
    experiment: cpu_500k
    seeds: [0]
    episodes: 64
    root: outputs/cpu_500k
    kept: docs/results/cpu_500k/runs
    reports: docs/results/paper/table2/cpu
    hours: 22                # 18 runs of ~80 min alone (on-policy ones faster: no replay updates)
  paper:
    experiment: paper
    seeds: [0, 1, 2]
    episodes: 2000
    root: outputs/paper
    kept: docs/results/paper/runs
    reports: docs/results/paper/table2/paper
