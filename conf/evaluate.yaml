# Evaluate a trained checkpoint or a baseline with the paper's table columns (mean ± std),
# the estimation bias (Q - discounted Monte-Carlo return) and a rollout GIF:
#   python recipes/evaluate.py checkpoint=outputs/train/scoop_balls/two_step_sd3/<ts> episodes=20
#   python recipes/evaluate.py checkpoint=<run_dir> env.quality=paper      # the other env quality (64² <-> 128²)
#   python recipes/evaluate.py checkpoint=<run_dir> 'resolutions=[1,1.5,2,3,4]'  # Fig. 9's transfer: transfer.md
#   python recipes/evaluate.py policy=heuristic env_name=scoop_balls episodes=20
#   python recipes/evaluate.py checkpoint=<run_dir> policy=random          # a baseline on the run's env
#   python recipes/evaluate.py policy=pretrained env_name=squeeze_double_walls episodes=32  # a shipped controller
defaults:
  - override hydra/job_logging: stdout
  - _self_

checkpoint: null      # a run dir (its newest valid checkpoint), a checkpoint folder or its state.pt
policy: trained       # trained | pretrained (shipped, needs env_name) | heuristic | random
env_name: null        # pretrained, and baselines without a checkpoint: the env (a conf/env name)
episodes: 10          # the paper evaluates 2000
num_envs: 8           # envs simulated together; episodes run in rounds of num_envs
seed: 12345           # initial states of the evaluation episodes (not those of training)
env:                  # overrides of the run's env config (null: keep)
  quality: null       # small | paper: evaluate at another resolution than training (field and simulation)
  resolution: null    # 2D tasks: the simulation's resolution factor (1 = 64² grid), the field kept on the
                      # training quality's grid (the paper's Fig. 9 transfer)
  max_steps: null     # episode length
  shape: null         # balance tasks: evaluate on another body (ball | cube | cross | octahedron): the
                      # paper's Table 3 transfer, e.g. checkpoint=<balance_ball run> env.shape=cube
resolutions: null     # a list of env.resolution factors: one evaluation each and transfer.md (Fig. 9)
gamma: null           # discount of the Monte-Carlo returns; null: the run's optim.gamma
video: true           # rollout.gif of the first episode (benchmark envs)
video_width: 256
video_every: 2        # keep one frame every this many control steps
fps: 25
out_dir: outputs/evaluate/${now:%Y-%m-%d_%H-%M-%S}  # results.json, results.md, rollout.gif
device: cpu
arch: cpu             # Taichi backend
threads: null         # Taichi CPU threads
torch_threads: 1
fast_compile: false

hydra:
  run:
    dir: .   # Hydra creates this folder even with no output_subdir; every output goes to its own option
  output_subdir: null
  job:
    chdir: false
