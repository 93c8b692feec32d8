# FEDG's learning check on balance (issue 14 item 8): the paper's method with and without FEDG at the fedg_check budget
# (experiment=fedg_check/<task>), three seeds; see docs/results/balance_fedg/README.md.
#   python recipes/reproduce.py results=balance_fedg
#   python recipes/reproduce.py results=balance_fedg 'only=[balance_ball:fedg_on:1]'
name: balance_fedg
describes: "FEDG's learning check on balance (issue 14 item 8)"
groups:
  - tasks: [balance_ball, balance_double_ball]
    methods:
      fedg_on: [algo=two_step_sd3, fedg=on]
      fedg_off: [algo=two_step_sd3, fedg=off]
    seeds: [0, 1, 2]
metrics: [eval/return, eval/metrics/keep_time]
budgets:
  cpu:
    experiment: fedg_check
    seeds: [0]
    episodes: 32
    root: outputs/balance_fedg
    kept: docs/results/balance_fedg/runs
    reports: docs/results/balance_fedg
