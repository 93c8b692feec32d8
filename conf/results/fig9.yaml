# Paper Fig. 9: a controller trained at one simulation resolution, evaluated at others (the fluid
# feature stays on the training quality's grid): the success rate on scoop_target_balls per
# resolution factor (1 = 64² grid; the paper trains at 128² = factor 2 and tests up to 256²).
#   python recipes/reproduce.py results=fig9 budget=cpu
name: fig9
describes: "Fig. 9: resolution transfer on scoop_target_balls"
groups:
  - tasks: [scoop_target_balls]
    methods:
      two_step_sd3: [algo=two_step_sd3]
      sac: [algo=sac]
metrics: [eval/return]
evaluations:
  evaluation: {}
  transfer:
    overrides: ["resolutions=[1,1.5,2,3,4]"]
    episodes: 32             # 4x costs ~16x a step at 1x
    column: Suc. Rate %
    title: success rate at
budgets:
  cpu:
    experiment: cpu_500k
    seeds: [0]
    episodes: 64
    root: outputs/cpu_500k
    kept: docs/results/cpu_500k/runs
    reports: docs/results/paper/fig9/cpu
    hours: 4
  paper:
    experiment: paper
    seeds: [0, 1, 2]
    episodes: 2000
    root: outputs/paper
    kept: docs/results/paper/runs
    reports: docs/results/paper/fig9/paper
