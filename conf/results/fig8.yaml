# Paper Fig. 8: sample efficiency of PPO against the paper's method on scoop_balls. The paper ran
# PPO for 50M frames against 5M for its method (10x); budget=cpu keeps the ratio at 4x (2M
# against 500k frames, ~5.5 h for PPO alone on the 2-core machine).
#   python recipes/reproduce.py results=fig8 budget=cpu
name: fig8
describes: "Fig. 8: PPO's sample efficiency on scoop_balls"
groups:
  - tasks: [scoop_balls]
    methods:
      two_step_sd3: [algo=two_step_sd3]
  - tasks: [scoop_balls]
    seeds: {paper: []}     # the cpu budget's long PPO run
    methods:
      ppo_2m: [algo=ppo, collector.total_frames=2000000, eval.every_frames=100000]
  - tasks: [scoop_balls]
    seeds: {cpu: []}       # the paper's
    methods:
      ppo_50m: [algo=ppo, collector.total_frames=50000000, eval.every_frames=500000]
metrics: [eval/return]
budgets:
  cpu:
    experiment: cpu_500k
    seeds: [0]
    episodes: 64
    root: outputs/cpu_500k
    kept: docs/results/cpu_500k/runs
    reports: docs/results/paper/fig8/cpu
    hours: 7
  paper:
    experiment: paper
    seeds: [0, 1, 2]
    episodes: 2000
    root: outputs/paper
    kept: docs/results/paper/runs
    reports: docs/results/paper/fig8/paper
