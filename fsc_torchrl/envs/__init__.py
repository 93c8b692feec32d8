"""The paper's benchmark tasks as batched TorchRL environments.

>>> from fsc_torchrl.envs import make_env, ENVS
>>> env = make_env("scoop_balls", num_envs=4, seed=0)   # batch_size [4], small (64^2) quality
"""

from .base import FluidSolidEnv, FluidTask, TaskOutput, field_shape, task_specs
from .registry import ENVS, env_config, make_env, make_task
from .gym import FluidSolidGymEnv, gym_id, register_all

register_all()  # gymnasium.make("fsc_torchrl/ScoopBalls-v0") etc.

__all__ = ["ENVS", "FluidSolidEnv", "FluidSolidGymEnv", "FluidTask", "TaskOutput", "env_config", "make_env", "make_task", "gym_id", "field_shape", "task_specs"]
