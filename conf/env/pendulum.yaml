# Sanity task: gymnasium's Pendulum-v1 through TorchRL's GymEnv (not a fluid task: no
# fluid_velocity, so features=none, and no task metrics). Used by recipes/train.py to check the
# learning code in about a minute: python recipes/train.py experiment=cpu/pendulum algo=td3
task: gym                 # recipes branch on this: make_env does not know it
gym_id: Pendulum-v1
max_steps: 200            # gymnasium's time limit (a truncation)
