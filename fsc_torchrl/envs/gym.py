"""Gymnasium versions of the benchmark envs for single-env use (NumPy in and out).

>>> import gymnasium, fsc_torchrl.envs
>>> env = gymnasium.make("fsc_torchrl/ScoopBalls-v0")          # kwargs override conf/env options
>>> obs, info = env.reset(seed=0)

The TorchRL env (``make_env``) is the one to train with: it is batched. This wrapper runs one
env of it and returns the observation vector; ``info`` holds the task metrics and the
sub-goal reward.
"""

from typing import Optional

import gymnasium
import numpy as np
import torch
from gymnasium import spaces

from .. import keys
from .registry import ENVS, make_env


def gym_id(name: str) -> str:
    """``scoop_balls`` -> ``fsc_torchrl/ScoopBalls-v0``."""
    return "fsc_torchrl/" + "".join(part.capitalize() for part in name.split("_")) + "-v0"


class FluidSolidGymEnv(gymnasium.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(self, name: str, render_mode: Optional[str] = None, render_width: int = 256, **overrides):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"unknown render_mode {render_mode!r}; valid: [None, 'rgb_array']")
        self.render_mode = render_mode
        self.render_width = render_width
        self.env = make_env(name, num_envs=1, **overrides)
        task = self.env.task
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(task.observation_dim,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(task.action_dim,), dtype=np.float32)
        self._td = None

    def _out(self, td):
        info = {k: float(v) for k, v in td[keys.METRICS].items()}
        info[keys.SUBGOAL_REWARD] = float(td[keys.SUBGOAL_REWARD])
        return td[keys.OBSERVATION][0].numpy().astype(np.float32), info

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is not None:
            self.env.set_seed(seed)
        self._td = self.env.reset()
        return self._out(self._td)

    def step(self, action):
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        a = torch.as_tensor(np.asarray(action, dtype=np.float32)).reshape(1, -1)
        nxt = self.env.step(self._td.set("action", a))["next"]
        self._td = nxt.exclude("reward", "done", "terminated", "truncated")
        obs, info = self._out(nxt)
        return obs, float(nxt["reward"]), bool(nxt["terminated"]), bool(nxt["truncated"]), info

    def render(self):
        if self.render_mode == "rgb_array":
            return self.env.render(self.render_width)[0].numpy()
        return None


def register_all() -> None:
    for name in ENVS:
        if gym_id(name) not in gymnasium.registry:
            gymnasium.register(gym_id(name), entry_point="fsc_torchrl.envs.gym:FluidSolidGymEnv",
                               kwargs={"name": name}, disable_env_checker=True)
