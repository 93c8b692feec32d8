# @package _global_
# A sweep through Hydra's joblib launcher: seeds x algos of the Pendulum check (cpu/pendulum),
# two jobs at a time, one core each (sync collection, one Taichi/torch thread), every run in
# outputs/sweep/<time>/<env>/<algo>/seed<k>; then one report over the sweep:
#   python recipes/train.py -m experiment=sweep/pendulum
#   python recipes/report.py 'runs=[outputs/sweep/<time>/pendulum/*/*]'
# The grid is hydra.sweeper.params (override on the command line: -m experiment=sweep/pendulum
# seed=0,1 algo=sd3,td3); a cluster takes another launcher (hydra/launcher=submitit_slurm or
# ray, installed separately), nothing else changes.
defaults:
  - /experiment/cpu/pendulum
  - override /hydra/launcher: joblib
run_dir: ${hydra:sweep.dir}/${env_name}/${algo.name}/seed${seed}
threads: 1
torch_threads: 1
collector:
  mode: sync                  # one process per job: the launcher's jobs use the cores
hydra:
  sweep:
    dir: outputs/sweep/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}  # unused: run_dir holds the run
  sweeper:
    params:
      seed: 0,1,2
      algo: td3,two_step_sd3
  launcher:
    n_jobs: 2
