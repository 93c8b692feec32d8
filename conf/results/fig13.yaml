# Paper Fig. 13: on balance_double_ball, FEDG against curriculum learning (the sub-goal reward
# for the first 25% of the frames) and reward merge (r + w r_Omega) (left), and FEDG's guide
# probability (right; the paper's default 0.3 is fedg_on).
#   python recipes/reproduce.py results=fig13 budget=cpu
name: fig13
describes: "Fig. 13: FEDG vs CL vs reward merge, guide probability, on balance_double_ball"
groups:
  - tasks: [balance_double_ball]
    methods:
      fedg_on: [algo=two_step_sd3, fedg=on]
      cl: [algo=two_step_sd3, fedg=cl]
      reward_merge: [algo=two_step_sd3, fedg=reward_merge]
      fedg_p0.1: [algo=two_step_sd3, fedg=on, fedg.guide_prob=0.1]
      fedg_p0.5: [algo=two_step_sd3, fedg=on, fedg.guide_prob=0.5]
      fedg_p0.7: [algo=two_step_sd3, fedg=on, fedg.guide_prob=0.7]
metrics: [eval/return, eval/metrics/keep_time]
budgets:
  cpu:
    experiment: fedg_check
    seeds: [0]
    episodes: 32
    root: outputs/balance_fedg          # the store of results=balance_fedg: its fedg_on runs are these sets' too
    kept: docs/results/balance_fedg/runs
    reports: docs/results/paper/fig13/cpu
    hours: 3
  paper:
    experiment: paper
    seeds: [0, 1, 2]
    episodes: 2000
    root: outputs/paper
    kept: docs/results/paper/runs
    reports: docs/results/paper/fig13/paper
