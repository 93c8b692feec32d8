"""Scripted baselines (the squeeze one is compared with random actions in test_squeeze.py)."""

import numpy as np
import pytest
import torch
from torchrl.envs.utils import RandomPolicy

from fsc_torchrl.envs import make_env
from fsc_torchrl.envs.heuristics import ScoopTargetHeuristic, make_heuristic


def _mean_returns(env, seeds) -> dict:
    """Mean episode return of the heuristic and of uniform random actions over ``seeds`` x
    ``num_envs`` episodes (each env seeded by ``env.set_seed``)."""
    out = {}
    for name in ("heuristic", "random"):
        returns = []
        for seed in seeds:
            env.set_seed(seed)
            torch.manual_seed(seed)
            policy = make_heuristic(env) if name == "heuristic" else RandomPolicy(env.action_spec)
            td = env.rollout(env.task.max_steps, policy, break_when_any_done=False)
            returns.append(td["next", "reward"].sum(1).mean().item())
        out[name] = float(np.mean(returns))
    return out


# Measured over 64 episodes (seeds 100-107 x 8 envs, small quality; mean +- standard error):
#   scoop_balls            heuristic 114.7 +- 17.9   random  58.1 +- 10.6
# and over 32 episodes (seeds 100-103):
#   squeeze_double_walls   heuristic 700.4 +- 57.0   random 322.6 +- 60.8
#   squeeze_target_balls   heuristic 354.4 +- 32.1   random  61.9 +- 24.3
# The tests below use 16 of those episodes (seeds 100, 101); the margins are about half the
# measured gaps. squeeze_single_wall is checked in test_squeeze.py. On scoop_target_balls the
# heuristic is not clearly better than random actions at small quality (64 episodes: 14.7 +- 5.9
# vs 4.0 +- 8.4; an open point of the tracker: the balls rise too slowly to be picked out), so it
# has no such test; its behaviour is tested below.
@pytest.mark.slow
@pytest.mark.parametrize("name, margin", [
    ("scoop_balls", 25.0),
    ("squeeze_double_walls", 150.0),
    ("squeeze_target_balls", 120.0),
])
def test_heuristic_beats_random(name, margin):
    env = make_env(name, num_envs=8, seed=0)
    returns = _mean_returns(env, seeds=(100, 101))
    print(name, returns)
    assert returns["heuristic"] > returns["random"] + margin, returns


def test_scoop_heuristic_plunges_to_the_floor_then_holds_upright_at_the_goal():
    env = make_env("scoop_balls", num_envs=2, seed=0)
    policy = make_heuristic(env)
    td = env.reset()
    bottoms, dist = [], []
    for t in range(env.task.max_steps):
        td = policy(td)
        assert td["action"].shape == (2, 3) and td["action"].abs().max() <= 1.0
        td = env.step(td)["next"]
        spoon = env.solver.driver_state()
        bottoms.append(spoon["center"][:, 0, 1] + policy.bottom)
        dist.append(np.linalg.norm(spoon["center"][:, 0] - np.array(env.task.config.goal), axis=1))
    bottoms, dist = np.array(bottoms), np.array(dist)
    assert (bottoms.min(0) < policy.floor + policy.floor_gap + 0.01).all()  # it dived to the floor
    assert (dist[-1] < 0.05).all()  # and holds the spoon at the goal
    assert (np.abs(env.solver.driver_state()["angle"][:, 0]) < 0.1).all()  # upright
    # a new episode dives again
    env.reset()
    policy(td)
    assert not policy._rising.any()


def test_unknown_family_has_no_heuristic():
    env = make_env("scoop_balls", num_envs=1, seed=0)
    env.task.__class__ = type("Other", (type(env.task),), {"__module__": "x.y.other"})
    with pytest.raises(ValueError, match="no heuristic"):
        make_heuristic(env)


def test_scoop_target_heuristic_picks_the_good_ball_with_a_clean_column():
    env = make_env("scoop_target_balls", num_envs=1, seed=0)
    policy = make_heuristic(env)
    assert isinstance(policy, ScoopTargetHeuristic)
    w = policy.half_width
    # ball 0 good, with a bad ball right above it; ball 2 good and alone but deeper; ball 4 good,
    # alone, higher; bad balls never qualify even when alone and highest
    pos = np.array([[[0.2, 0.40], [0.2 + 0.5 * w, 0.45], [0.5, 0.30], [0.62, 0.10], [0.85, 0.42], [0.05, 0.5]]])
    bad = np.array([[False, True, False, True, False, True]])
    assert policy._target_ball(pos, bad).tolist() == [4]
    pos[0, 4, 1] = 0.2  # now ball 2 (higher, clean) wins over ball 4
    assert policy._target_ball(pos, bad).tolist() == [2]
    pos[0, 3] = [0.5, 0.33]  # a bad ball above ball 2's dive depth spoils its column
    assert policy._target_ball(pos, bad).tolist() == [4]


def test_scoop_target_heuristic_hovers_then_dives_under_a_good_ball_and_rises():
    env = make_env("scoop_target_balls", num_envs=2, seed=0)
    policy = make_heuristic(env)
    td = env.reset()
    heights, phases = [], []
    for t in range(env.task.max_steps):
        if t == policy.wait_steps:
            k = policy._target_ball(env.solver.body_state()["position"], env.task.bad_balls)
            assert not env.task.bad_balls[np.arange(2), k].any()
        td = env.step(policy(td))["next"]
        heights.append(env.solver.driver_state()["center"][:, 0, 1])
        phases.append(policy.phase.copy())
    heights, phases = np.array(heights), np.array(phases)
    assert (phases[: policy.wait_steps - 1] == policy.HOVER).all()
    hover = heights[20: policy.wait_steps - 1]  # it brakes the spoon's initial dive and holds it up
    assert (hover > policy.hover_height - 0.08).all() and (hover < policy.hover_height + 0.03).all()
    assert (heights[policy.wait_steps:].min(0) < policy.hover_height - 0.15).all()  # dived into the fluid
    assert (phases == policy.RISE).any(0).all()  # and came back up
