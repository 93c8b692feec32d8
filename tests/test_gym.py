"""Gymnasium registration of the benchmark envs (single env, NumPy in/out)."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.passive_env_checker import env_render_passive_checker

import fsc_torchrl.envs  # noqa: F401  (registers the ids)
from fsc_torchrl.envs import ENVS, gym_id


#: the wrapper is the same for every env (tests/test_envs.py checks each env's specs): one env per
#: task family, each built at batch 1 (an env's compile costs 10-15 s)
CHECKED = ["scoop_balls", "squeeze_target_balls", "balance_ball", "music_double"]  # music: two spouts, marked frames


def test_every_env_is_registered():
    for name in ENVS:
        assert gymnasium.spec(gym_id(name)).kwargs == {"name": name}


@pytest.mark.parametrize("name", CHECKED)
def test_gymnasium_env_checker(name):
    env = gymnasium.make(gym_id(name), render_mode="rgb_array", render_width=64)
    # the render check on this env itself: check_env's own would build and reset a second env in
    # "rgb_array", the only declared mode (one more compile of the task's kernels)
    assert env.unwrapped.metadata["render_modes"] == ["rgb_array"]
    check_env(env.unwrapped, skip_render_check=True)
    env_render_passive_checker(env.unwrapped)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert isinstance(reward, float) and not terminated and not truncated
    assert "subgoal_reward" in info and "unstable" in info
    assert set(env.unwrapped.env.task.metric_keys) <= set(info)
    frame = env.render()
    size = env.unwrapped.env.layout.domain.size  # the frame has the domain's aspect (3D: a front view)
    assert frame.shape[1:] == (64, 3) and abs(frame.shape[0] - 64 * size[1] / size[0]) <= 1, frame.shape


def test_gym_id_naming():
    assert gym_id("scoop_balls") == "fsc_torchrl/ScoopBalls-v0"
