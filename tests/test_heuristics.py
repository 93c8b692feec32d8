"""Scripted baselines against the stored random-actions baselines (squeeze_single_wall's in test_squeeze.py)."""

import numpy as np
import pytest
import torch

from fsc_torchrl.envs import make_env
from fsc_torchrl.envs.heuristics import ScoopTargetHeuristic, make_heuristic
from fsc_torchrl.training.baselines import load_baselines


def _heuristic_returns(env, seed) -> np.ndarray:
    """Episode returns of the task's heuristic on ``num_envs`` episodes from ``env.set_seed(seed)``."""
    env.set_seed(seed)
    torch.manual_seed(seed)
    td = env.rollout(env.task.max_steps, make_heuristic(env), break_when_any_done=False)
    return td["next", "reward"].sum(1).squeeze(-1).numpy()


# The random-actions reference is the stored baseline (fsc_torchrl/training/baselines.json, small
# quality, evaluate's protocol: mean +- standard error), as the shipped controllers' check uses it:
#   scoop_balls            random  51.5 +-  4.0 (512 episodes)   heuristic  99.2 +-  6.4
#   scoop_target_balls     random  -3.2 +-  4.5 (256 episodes)   heuristic 105.6 +-  9.2
#   squeeze_double_walls   random 409.5 +- 33.2  (64 episodes)   heuristic 765.7 +- 34.5
#   squeeze_target_balls   random  48.8 +- 24.6  (64 episodes)   heuristic 387.7 +- 20.8
# The tests run the heuristic on 8 episodes (seed 100; the runs are deterministic), where it leads
# that reference by 167 (scoop_balls), 88 (scoop_target_balls), 274 (squeeze_double_walls) and
# 231 (squeeze_target_balls); the margins are about half of those leads (scoop_target_balls'
# returns are all-or-nothing per episode, a good ball scooped early ~200, a bad one alone ~-70).
# squeeze_single_wall is checked in test_squeeze.py.
@pytest.mark.slow
@pytest.mark.parametrize("name, margin", [
    ("scoop_balls", 80.0),
    ("scoop_target_balls", 45.0),
    ("squeeze_double_walls", 150.0),
    ("squeeze_target_balls", 120.0),
])
def test_heuristic_beats_random(name, margin):
    env = make_env(name, num_envs=8, seed=0)
    random_actions = load_baselines(name, env.task.config.quality)["random"]
    returns = _heuristic_returns(env, seed=100)
    print(f"\n{name}: heuristic {returns.mean():.1f} over {len(returns)} episodes, random actions "
          f"{random_actions['mean']:.1f} +- {random_actions['se']:.1f}")
    assert returns.mean() > random_actions["mean"] + margin, (returns, random_actions)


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


def test_a_task_without_a_heuristic_gets_a_value_error_listing_them():
    env = make_env("scoop_balls", num_envs=1, seed=0)
    env.task.__class__ = type("Other", (type(env.task),), {"heuristic_name": None})
    with pytest.raises(ValueError, match=r"no heuristic for task Other \(heuristic_name=None\).*'scoop_target'"):
        make_heuristic(env)


def test_scoop_target_heuristic_picks_a_reachable_good_ball_with_a_clean_column_near_the_spoon():
    env = make_env("scoop_target_balls", num_envs=1, seed=0)
    policy = make_heuristic(env)
    assert isinstance(policy, ScoopTargetHeuristic)
    w, cx = policy.half_width, policy.cavity_x
    # good ball 0 with bad ball 1 in its column, good ball 2 alone, bad ball 3 alone
    pos = np.array([[[0.3, 0.35], [0.3 + 0.5 * w, 0.35], [0.6, 0.35], [0.85, 0.35]]])
    bad = np.array([[False, True, False, True]])
    over = lambda x: np.array([x - cx])  # the spoon x that centres its cavity at x
    assert policy._target_ball(pos, bad, over(0.3)).tolist() == [2]  # a clean column beats a short way
    pos[0, 1, 0] = 0.95  # both columns clean: the one nearer the spoon; never a bad ball
    assert policy._target_ball(pos, bad, over(0.3)).tolist() == [0]
    assert policy._target_ball(pos, bad, over(0.6)).tolist() == [2]
    assert policy._target_ball(pos, bad, over(0.85)).tolist() == [2]
    # a ball the cavity cannot reach (the handle hits the left wall first) is not picked
    pos[0, 0, 0] = policy.x_min + cx - 0.1
    assert policy._target_ball(pos, bad, np.array([policy.x_min])).tolist() == [2]


def test_scoop_target_heuristic_dives_beside_the_ball_slides_under_it_and_rises():
    env = make_env("scoop_target_balls", num_envs=2, seed=0)
    policy = make_heuristic(env)
    td = env.reset()
    log = []
    for _ in range(120):
        td = policy(td)
        assert td["action"].shape == (2, 3) and td["action"].abs().max() <= 1.0
        td = env.step(td)["next"]
        spoon = env.solver.driver_state()["center"][:, 0]
        ball = env.solver.body_state()["position"][np.arange(2), policy.target]
        log.append((policy.phase.copy(), spoon.copy(), ball.copy(), policy.target.copy()))
    phases = np.array([p for p, _, _, _ in log])
    assert not env.task.bad_balls[np.arange(2), log[0][3]].any()  # the target is a good ball
    assert (phases == policy.RISE).any(0).any()  # (a ball pushed along can keep the other sweeping)
    for i in range(2):
        seen = phases[:, i]
        assert seen[0] == policy.DIVE and (seen == policy.SWEEP).any()
        t_sweep = int(np.argmax(seen == policy.SWEEP))
        _, spoon, ball, _ = log[t_sweep]
        # it reached the sweep depth (the rim under the ball) beside the ball, not over it
        assert spoon[i, 1] < ball[i, 1] - policy.margin + 0.03
        assert abs(spoon[i, 0] + policy.cavity_x - ball[i, 0]) > 0.5 * abs(policy.side_offset)
        if not (seen == policy.RISE).any():
            continue
        t_rise = int(np.argmax(seen == policy.RISE))
        _, spoon, ball, _ = log[t_rise]
        assert abs(spoon[i, 0] + policy.cavity_x - ball[i, 0]) < policy.half_width  # cavity under the ball
        later = np.array([s[i, 1] for _, s, _, _ in log[t_rise:]])
        assert later[-1] > later[0]  # and rising
    # a new episode dives again at a new target
    policy(env.reset())
    assert (policy.phase == policy.DIVE).all()
