# One command per table and figure (recipes/reproduce.py): a result set of conf/results/ at a budget.
#   python recipes/reproduce.py results=table1 budget=cpu            # train, evaluate, keep, report
#   python recipes/reproduce.py results=table1 budget=cpu dry_run=true
#   python recipes/reproduce.py results=cpu_500k 'only=[scoop_balls:td3:1]'
# Any field of the set can be overridden, e.g. 'results.budgets.cpu.seeds=[0,1,2]'.
defaults:
  - results: table1
  - override hydra/job_logging: stdout
  - _self_

budget: cpu          # cpu: runs end to end on a 2-core machine, results in docs/results/ | paper: the paper's settings (GPU)
only: null           # a list of task:label:seed: only these runs of the set (the report still covers every kept run)
dry_run: false       # print the plan (each run's state and command) and check the configs; train nothing
report_only: false   # write the report from the kept runs; train and evaluate nothing
check: true          # compose and validate every planned run's training config before the first run starts

hydra:
  run:
    dir: .   # Hydra creates this folder even with no output_subdir; every output goes to its own option
  output_subdir: null
  job:
    chdir: false
