# Roll out a policy on one benchmark env and write a GIF a person can watch:
#   python recipes/rollout.py env=scoop_balls policy=heuristic out=outputs/scoop.gif
defaults:
  - env: scoop_balls   # config group conf/env/: one of fsc_torchrl.envs.ENVS (options: env.quality=paper, ...)
  - override hydra/job_logging: stdout
  - _self_

policy: heuristic      # heuristic | random | zero | pretrained (the shipped controller; env options are its own)
steps: null            # control steps; null: the env's episode length
seed: 0
out: outputs/rollout/${hydra:runtime.choices.env}_${policy}.gif
width: 256             # frame width (pixels)
every: 2               # keep one frame every `every` control steps
fps: 25
arch: cpu
threads: null

hydra:
  run:
    dir: .   # Hydra creates this folder even with no output_subdir; every output goes to its own option
  output_subdir: null
  job:
    chdir: false
