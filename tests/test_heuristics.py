"""Scripted baselines (the squeeze one is compared with random actions in test_squeeze.py)."""

import numpy as np
import pytest

from fsc_torchrl.envs import make_env
from fsc_torchrl.envs.heuristics import make_heuristic


def test_scoop_heuristic_dips_then_brings_the_spoon_upright_to_the_goal():
    # (It is not yet clearly better than random actions: 4 envs x 150 steps, seed 0: 94 per env
    # vs 46-98 for random actions over three torch seeds; see the issue notes.)
    env = make_env("scoop_balls", num_envs=2, seed=0)
    policy = make_heuristic(env)
    td = env.reset()
    lowest, dist = [], []
    for t in range(120):
        td = policy(td)
        assert td["action"].shape == (2, 3) and td["action"].abs().max() <= 1.0
        td = env.step(td)["next"]
        spoon = env.solver.driver_state()
        lowest.append(spoon["center"][:, 0, 1].copy())
        dist.append(np.linalg.norm(spoon["center"][:, 0] - np.array(env.task.config.goal), axis=1))
    lowest = np.array(lowest)
    assert (lowest[: policy.dip_steps].min(0) < 0.5).all()  # it dipped into the fluid
    assert (np.array(dist)[-1] < 0.1).all()  # and came back to the goal
    assert (np.abs(env.solver.driver_state()["angle"][:, 0]) < 0.2).all()  # upright


def test_unknown_family_has_no_heuristic():
    env = make_env("scoop_balls", num_envs=1, seed=0)
    env.task.__class__ = type("Other", (type(env.task),), {"__module__": "x.y.other"})
    with pytest.raises(ValueError, match="no heuristic"):
        make_heuristic(env)
