# Ship a trained controller: python recipes/export_controller.py checkpoint=<run_dir> name=<task>
defaults:
  - override hydra/job_logging: stdout
  - _self_

checkpoint: null      # a run dir (its newest valid checkpoint), a checkpoint folder or its state.pt
name: null            # the task it controls: evaluate / rollout find it by this name
out_dir: null         # null: the package's fsc_torchrl/training/pretrained/
info: {}              # provenance kept in the file (e.g. the evaluation it was chosen by)

hydra:
  run:
    dir: .   # Hydra creates this folder even with no output_subdir; every output goes to its own option
  output_subdir: null
  job:
    chdir: false
