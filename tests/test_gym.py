"""Gymnasium registration of the benchmark envs (single env, NumPy in/out)."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import fsc_torchrl.envs  # noqa: F401  (registers the ids)
from fsc_torchrl.envs import ENVS, gym_id


@pytest.mark.parametrize("name", ENVS)
def test_gymnasium_env_checker(name):
    env = gymnasium.make(gym_id(name), render_mode="rgb_array", render_width=64)
    check_env(env.unwrapped, skip_render_check=False)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert isinstance(reward, float) and not terminated and not truncated
    assert "subgoal_reward" in info and "unstable" in info
    assert set(env.unwrapped.env.task.metric_keys) <= set(info)
    assert env.render().shape == (64, 64, 3)


def test_gym_id_naming():
    assert gym_id("scoop_balls") == "fsc_torchrl/ScoopBalls-v0"
