# Compare training runs: mean ± std convergence curves over seeds (one line per method, read
# from the runs' CSV logs) and a Markdown table of final evaluation returns and task metrics.
#   python recipes/report.py 'runs=[outputs/train/scoop_balls/*/*]'
#   python recipes/report.py 'runs=[dir1,dir2,dir3]' out_dir=outputs/report/scoop
defaults:
  - override hydra/job_logging: stdout
  - _self_

runs: []              # run dirs or glob patterns (quote the list for the shell)
group_by: [algo.name, exploration.kind, features.kind, fedg.enabled]  # runs equal on these are seeds of one method
metric: eval/return   # the logged scalar plotted against env frames
evaluation: evaluation  # <run_dir>/<this>/results.json gives the pooled column (recipes/evaluate.py out_dir=...)
out_dir: outputs/report/${now:%Y-%m-%d_%H-%M-%S}  # convergence_<env>.png, comparison.md, comparison.json

hydra:
  run:
    dir: .   # Hydra creates this folder even with no output_subdir; every output goes to its own option
  output_subdir: null
  job:
    chdir: false
