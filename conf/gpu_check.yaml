# The GPU check (recipes/gpu_check.py): schedule agreement, benchmarks and a short training run in
# one JSON. On a CUDA machine (under 10 minutes):
#   python recipes/gpu_check.py                                  # -> outputs/gpu_check/<time>/gpu_check.json
# A CPU dry run of the same script (tiny sizes; the test suite runs this, tests/test_gpu_check.py):
#   python recipes/gpu_check.py arch=cpu threads=1 fast_compile=true agreement.steps=3 \
#     benchmark.scenes.paper2d=[1,2] benchmark.scenes.paper3d=[1,2] benchmark.steps=3 \
#     benchmark.max_warmup_steps=3 train.total_frames=400 train.frames_per_batch=200 train.init_random_frames=200
# Every size and count below is an option (a Hydra override).
defaults:
  - _self_
  - override hydra/job_logging: stdout  # log to the console only

arch: cuda            # Taichi backend of the GPU side: cuda | gpu | cpu (cpu: the dry run of this script)
device: null          # torch device of the training run; null: cuda when arch is cuda/gpu, else cpu
threads: null         # Taichi CPU threads of every process that simulates on the CPU; null: all cores
torch_threads: 1      # torch intra-op threads of the training run
fast_compile: false   # Taichi without advanced optimisations everywhere (faster compiles; the CPU dry run)
out_dir: outputs/gpu_check/${now:%Y-%m-%d_%H-%M-%S}  # gpu_check.json, logs/, agreement/, benchmark/, train/
phases: [agreement, benchmark, train]  # any subset, run in this order
budget_s: 540         # no phase subprocess starts after this many seconds; each is cut off at the budget's end
timeout_s: 300        # wall-clock limit of one phase subprocess (s)

agreement:            # the GPU schedule (particle_parallel on `arch`) against the CPU one (env_parallel on cpu)
  num_envs: 2         # envs per scene (env k starts from the spec's state of seed + k)
  steps: 10           # control steps per scene (all substeps of the scene each)
  seed: 0             # initial states
  command_seed: 123   # the spoon's actions in [-1, 1]^3 and the squeeze walls' accelerations, every step
  wall_accel: 30.0    # squeeze walls: accelerations drawn from U[-wall_accel, wall_accel] (m/s^2; the task's scale)
  atol: 1.0e-4        # particle and body positions (m), as tests/test_solver.py's schedule agreement test
  driver_atol: 1.0e-6 # spoon centre and wall positions (m), kinematic: as the same test
  repeat: true        # run the particle_parallel side twice (GPU float atomics: run-to-run differences)
  parallel: true      # run the sides at the same time (separate processes)
  scenes:             # name: {spec: scoop | squeeze | balance, quality (resolution factor), coupling: shared | two_phase}
    scoop_shared: {spec: scoop, quality: 1.0, coupling: shared}
    scoop_two_phase: {spec: scoop, quality: 1.0, coupling: two_phase}
    squeeze: {spec: squeeze, quality: 1.0, coupling: shared}
    balance_small: {spec: balance, quality: 0.5, coupling: shared}  # 3D, the balance tasks' small quality

benchmark:            # recipes/benchmark.py scene=<name> num_envs=<n> arch=<arch> for every pair below
  scenes:             # scene name (fsc_torchrl.sim.scenes.SCENES) -> env counts
    paper2d: [1, 64, 256]
    paper3d: [1, 16]
  steps: 30           # timed control steps per run
  warmup_steps: null  # untimed steps after the compile step; null: the recipe's automatic warm-up
  max_warmup_steps: 400  # cap on the automatic warm-up (paper3d: until the spout's pool is full)

train:                # one short recipes/train.py run with arch=<arch> device=<device>
  experiment: cpu/scoop_balls  # a conf/experiment/ preset
  total_frames: 4000
  frames_per_batch: 400
  init_random_frames: 1200
  num_envs: 8         # envs of the training collector
  eval_episodes: 8    # the final evaluation (the only one: eval.every_frames = total_frames)
  eval_num_envs: 8
  collector_mode: auto  # auto | sync | async
  overrides: []       # further train.py overrides, e.g. [algo=td3]

hydra:
  run:
    dir: ${out_dir}
  output_subdir: null # no .hydra/ config dump
  job:
    chdir: false
