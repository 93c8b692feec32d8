# FEDG's learning check on music_single (issue 15 item 5): the paper's method with and without FEDG at the fedg_check budget
# (experiment=fedg_check/<task>), three seeds; see docs/results/music_fedg/README.md.
#   python recipes/reproduce.py results=music_fedg
#   python recipes/reproduce.py results=music_fedg 'only=[music_single:fedg_on:1]'
#   python recipes/reproduce.py results=music_fedg budget=cpu_500k 'only=[music_single:fedg_off:0]'   # 500k frames, Ray workers
name: music_fedg
describes: "FEDG's learning check on music_single (issue 15 item 5)"
groups:
  - tasks: [music_single]
    methods:
      fedg_on: [algo=two_step_sd3, fedg=on]
      fedg_off: [algo=two_step_sd3, fedg=off]
    seeds: [0, 1, 2]
metrics: [eval/return, eval/metrics/notes_played]
budgets:
  cpu:
    experiment: fedg_check
    seeds: [0]
    episodes: 32
    root: outputs/music_fedg
    kept: docs/results/music_fedg/runs
    reports: docs/results/music_fedg
  cpu_500k:                          # five times the frames: at 100k no run holds the ball yet
    experiment: fedg_500k
    seeds: [0, 1, 2]
    episodes: 32
    overrides: [collector=ray]       # simulation beside learning (docs/benchmark/ray_collection/)
    root: outputs/music_fedg_500k
    kept: docs/results/music_fedg/cpu_500k/runs
    reports: docs/results/music_fedg/cpu_500k
    hours: 8
