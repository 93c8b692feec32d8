# Paper Fig. 7: the two-step against the three-step max Bellman operator in SD3 on both scoop tasks.
#   python recipes/reproduce.py results=fig7 budget=cpu
name: fig7
describes: "Fig. 7: B_2-step-SD3 against B_3-step-SD3 on scoop"
groups:
  - tasks: [scoop_balls, scoop_target_balls]
    methods:
      two_step_sd3: [algo=two_step_sd3]
      n_step_sd3: [algo=n_step_sd3]      # num_steps 3: the max over the 1-, 2- and 3-step targets
metrics: [eval/return]
budgets:
  cpu:
    experiment: cpu_500k
    seeds: [0]
    episodes: 64
    root: outputs/cpu_500k
    kept: docs/results/cpu_500k/runs
    reports: docs/results/paper/fig7/cpu
    hours: 5.5
  paper:
    experiment: paper
    seeds: [0, 1, 2]
    episodes: 2000
    root: outputs/paper
    kept: docs/results/paper/runs
    reports: docs/results/paper/fig7/paper
