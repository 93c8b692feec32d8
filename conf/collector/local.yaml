# How a run collects its frames on this machine (fsc_torchrl/training/collection.py).
# collector=ray (conf/collector/ray.yaml) runs the simulator on Ray workers instead.
backend: local
mode: auto                  # auto | sync | async: async simulates in a worker process while the learner
                            # updates (policy lag: one batch); auto = async for off-policy algos on >= 2 cores
num_envs: 8                 # envs simulated together (one batched env)
frames_per_batch: 400       # frames per collector batch (a multiple of num_envs)
total_frames: 40000         # training budget in env frames (a multiple of frames_per_batch)
init_random_frames: 4000    # uniform random actions first (off-policy warm-up; ignored by ppo)
init_policy: random         # who acts for those frames: random (uniform) | heuristic (the task's scripted
                            # controller plus noise, in this process: fsc_torchrl/training/warmup.py)
init_noise: 0.3             # init_policy=heuristic: Gaussian std added per action component (actions in [-1, 1])
