# Physics validation of the MPM simulator.
#   python recipes/validate_physics.py case=<dam_break|hydrostatic|flotation|rigidity|buoyant_rise> out_dir=DIR
# writes DIR/<name>.json and DIR/<name>.png. Case parameters live in conf/case/<name>.yaml and can
# be overridden on the command line, e.g. case.cells_per_a=32 case.duration_s=0.25.
defaults:
  - case: dam_break
  - override hydra/job_logging: stdout  # log to the console only: no <job>.log file
  - _self_

out_dir: outputs/validation
arch: cpu            # Taichi backend: cpu | cuda | gpu | auto
threads: null        # CPU worker threads (null: all available cores)
fast_compile: false  # shorter kernel compiles, slower kernels (for quick checks)
strict: false        # exit with status 1 if a check fails

hydra:
  run:
    dir: ${out_dir}    # no timestamped outputs/ folder
  output_subdir: null  # no .hydra/ config dump
  job:
    chdir: false       # keep the caller's working directory
