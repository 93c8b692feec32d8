# Paper Table 3: the paper's method with FEDG trained on balance_ball, its keep time (steps until
# a bound is hit) on the other bodies without retraining, in episodes of up to 4000 steps (the
# paper reports keep times above the training episodes' 1000).
#   python recipes/reproduce.py results=table3 budget=cpu
name: table3
describes: "Table 3: shape transfer of a balance_ball controller"
groups:
  - tasks: [balance_ball]
    methods:
      fedg_on: [algo=two_step_sd3, fedg=on]
    seeds: {cpu: [0, 1, 2]}
  - tasks: [balance_ball]
    methods:
      fedg_off: [algo=two_step_sd3, fedg=off]  # at budget=cpu seed 2 is the shipped balance_ball controller
metrics: [eval/return, eval/metrics/keep_time]
evaluations:
  evaluation: {}
  ball:
    overrides: [env.max_steps=4000]
    column: Keep Time
    title: ball
  cube:
    overrides: [env.shape=cube, env.max_steps=4000]
    column: Keep Time
    title: cube
  cross:
    overrides: [env.shape=cross, env.max_steps=4000]
    column: Keep Time
    title: cross
  octahedron:
    overrides: [env.shape=octahedron, env.max_steps=4000]
    column: Keep Time
    title: octahedron
budgets:
  cpu:
    experiment: fedg_check
    seeds: [0, 1, 2]
    episodes: 32
    root: outputs/balance_fedg          # the store of results=balance_fedg: its fedg_on runs are these sets' too
    kept: docs/results/balance_fedg/runs
    reports: docs/results/paper/table3/cpu
    hours: 1.5
  paper:
    experiment: paper
    seeds: [0, 1, 2]
    episodes: 2000
    root: outputs/paper
    kept: docs/results/paper/runs
    reports: docs/results/paper/table3/paper
