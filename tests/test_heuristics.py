"""Scripted baselines (the squeeze one is compared with random actions in test_squeeze.py)."""

import numpy as np
import pytest
import torch
from torchrl.envs.utils import RandomPolicy

from fsc_torchrl.envs import make_env
from fsc_torchrl.envs.heuristics import make_heuristic


def test_scoop_heuristic_beats_random():
    # measured (small quality, 8 envs, seed 0, 150 steps): heuristic 110.7 per env, random actions
    # 41.4 / 41.7 / 23.8 over torch seeds 0 / 1 / 2
    env = make_env("scoop_balls", num_envs=8, seed=0)
    returns = {}
    for name, policy in (("heuristic", make_heuristic(env)), ("random", RandomPolicy(env.action_spec))):
        env.set_seed(0)
        torch.manual_seed(0)
        td = env.rollout(150, policy, break_when_any_done=False)
        returns[name] = td["next", "reward"].sum(1).mean().item()
    assert returns["heuristic"] > 2 * returns["random"] + 20, returns


def test_scoop_heuristic_dips_then_brings_the_spoon_upright_to_the_goal():
    env = make_env("scoop_balls", num_envs=2, seed=0)
    policy = make_heuristic(env)
    td = env.reset()
    lowest, dist = [], []
    for t in range(env.task.max_steps):
        td = policy(td)
        assert td["action"].shape == (2, 3) and td["action"].abs().max() <= 1.0
        td = env.step(td)["next"]
        spoon = env.solver.driver_state()
        lowest.append(spoon["center"][:, 0, 1].copy())
        dist.append(np.linalg.norm(spoon["center"][:, 0] - np.array(env.task.config.goal), axis=1))
    lowest = np.array(lowest)
    assert (lowest[: policy.dip_steps].min(0) < 0.5).all()  # it dipped into the fluid
    dist = np.array(dist)
    assert (dist[-1] < 0.25).all() and (dist[-1] < 0.5 * dist[policy.dip_steps]).all()  # and heads back to the goal
    assert (np.abs(env.solver.driver_state()["angle"][:, 0]) < 0.2).all()  # upright


def test_unknown_family_has_no_heuristic():
    env = make_env("scoop_balls", num_envs=1, seed=0)
    env.task.__class__ = type("Other", (type(env.task),), {"__module__": "x.y.other"})
    with pytest.raises(ValueError, match="no heuristic"):
        make_heuristic(env)
