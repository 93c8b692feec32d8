"""The five ball tasks' rewards recomputed, step by step, from the raw simulator state.

Scoop (paper Eq. 5; :mod:`fsc_torchrl.envs.scoop` docstring)::

    r = w1 f(x* - x_s) + I(#in >= 2) [w2 f(v_s) + w3 f(theta_s)],   f(.) = A exp(-|.|^2)
    A = #in^2                      (scoop_balls)
    A = w+ #in+ - w- #in-          (scoop_target_balls; the gate still counts all balls in the spoon)

with x_s, v_s, theta_s the spoon's centre, linear velocity and angle and #in the balls whose
centre lies in the spoon's cavity.

Squeeze (:mod:`fsc_torchrl.envs.squeeze` docstring): reward = balls in the net (good minus bad
in the target variant), where a ball is in the net from the first step its centre is inside the
net's interior box on (the latch; cleared on reset).

Nothing here calls the tasks' own reward code (``evaluate``, ``balls_in_spoon``,
``balls_inside_net``, ``in_net``): the cavity and the net box are re-derived from the documented
geometry and the task config's constants, the in-net latch is kept here from the ball positions,
and the spoon frame is built from its angle. The rollouts are driven by the scripted heuristics
(plus a tilt of the spoon, so that the angle term is tested away from theta = 0) and are checked
to *discriminate*: each ablation of the formula (a term dropped or negated, the gate removed or
moved, the counts not squared, a bad ball counted as good, no latch, ...) differs from the env's
reward at some step by far more than the tolerance, so a bug of that kind would fail the test.

Run: ``OMP_NUM_THREADS=1 python -m pytest -q -p no:cacheprovider tests/test_rewards.py`` (~40 s on 2 CPU cores).
"""

import numpy as np
import pytest
import torch

from fsc_torchrl.envs import make_env
from fsc_torchrl.envs.heuristics import make_heuristic

RTOL, ATOL = 1e-6, 1e-6  #: the env reports float32 rewards
DISCRIMINATE = 1e-3  #: an ablation must miss the env's reward by more than this at some step


# -- scoop: paper Eq. 5 -------------------------------------------------------------------------


def cavity_box(spoon):
    """The cavity ``(lo, hi)`` in the spoon's frame, from the :class:`~fsc_torchrl.sim.scenes.SpoonGeometry`
    diagram: the handle (length L) runs from the origin along +x, a wall of thickness t hangs from
    its end, the cavity is W wide and D deep below y = 0: x in [L + t, L + t + W], y in [-D, 0]."""
    L, W, D, t = spoon.handle_length, spoon.cavity_width, spoon.cavity_depth, spoon.thickness
    return np.array([L + t, -D]), np.array([L + t + W, 0.0])


def balls_in_cavity(balls, center, angle, lo, hi):
    """``[B, n]`` bool: ball centre inside the cavity box (boundary included), i.e.
    ``lo <= R(theta)^T (p - x_s) <= hi`` (scoop docstring: "balls whose centre lies in the spoon's cavity")."""
    d = balls - center[:, None, :]
    cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]
    local = np.stack([cos * d[..., 0] + sin * d[..., 1], -sin * d[..., 0] + cos * d[..., 1]], axis=-1)
    return np.all((local >= lo) & (local <= hi), axis=-1)


def count_factor(n_good, n_bad, target, weight_good, weight_bad):
    """A of f(.) = A exp(-|.|^2): #in^2 (Eq. 5, scoop balls: every ball is good) or
    w+ #in+ - w- #in- (paper 5.2, scoop target balls)."""
    if target:
        return weight_good * n_good - weight_bad * n_bad
    return (n_good + n_bad).astype(np.float64) ** 2


def eq5(A, n_in, center, velocity, angle, goal, weights, min_in):
    """Paper Eq. 5: ``w1 f(x* - x_s) + I(#in >= min_in) [w2 f(v_s) + w3 f(theta_s)]`` with
    ``f(.) = A exp(-|.|^2)`` (squared Euclidean norms); arrays over any leading axes."""
    w1, w2, w3 = weights
    f = lambda sq_norm: A * np.exp(-sq_norm)
    goal_term = w1 * f(np.sum((np.asarray(goal) - center) ** 2, axis=-1))
    rest = w2 * f(np.sum(velocity**2, axis=-1)) + w3 * f(angle**2)
    return goal_term + np.where(n_in >= min_in, rest, 0.0)


def tilt(action, t, start=100, period=16, amplitude=0.5):
    """From step ``start`` on, replace the heuristic's angular action by a square wave: the spoon
    tilts up to ~0.5 rad with the balls still in it (the heuristic holds it upright otherwise)."""
    if t < start:
        return action
    action = action.clone()
    action[:, 2] = amplitude * np.sign(np.sin(2 * np.pi * (t - start + 0.5) / period))
    return action


#: a seed whose heuristic episodes (2 envs) scoop: 0 balls / 1 then 2 balls (scoop_balls);
#: 1 good + 1 bad / alternately 1 and 2 balls (scoop_target_balls)
SCOOP_SEEDS = {"scoop_balls": 4, "scoop_target_balls": 6}


def _rotation(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


@pytest.mark.parametrize("name", sorted(SCOOP_SEEDS))
def test_scoop_reward_is_eq5_of_the_simulator_state(name):
    """Every step of a heuristic episode (2 envs, 150 steps, the spoon tilted from step 100 on):
    the env's reward is Eq. 5 of the spoon and ball state, its metrics the counts in the cavity."""
    env = make_env(name, num_envs=2, seed=SCOOP_SEEDS[name])
    task, cfg, solver = env.task, env.task.config, env.solver
    target = cfg.target_balls
    policy = make_heuristic(env)
    lo, hi = cavity_box(task.scene.spoon)
    td = env.reset()
    n_balls = solver.body_state()["position"].shape[1]
    if target:
        bad = task.bad_balls
        assert (bad.sum(1) == cfg.n_bad).all()
        np.testing.assert_array_equal(td["observation"][:, -n_balls:].numpy(), bad.astype(np.float32))  # c
    else:
        bad = np.zeros((env.num_envs, n_balls), dtype=bool)
    rec = {k: [] for k in ("reward", "n_good", "n_bad", "center", "velocity", "angle")}
    for t in range(cfg.max_steps):
        td = policy(td)
        td["action"] = tilt(td["action"], t)
        td = env.step(td)["next"]
        assert not td["metrics", "unstable"].any()  # (an unstable env's reward is 0 by the env's rule)
        balls = solver.body_state()["position"]
        spoon = solver.driver_state()
        center, velocity, angle = spoon["center"][:, 0], spoon["velocity"][:, 0], spoon["angle"][:, 0]
        np.testing.assert_allclose(spoon["rotation"][:, 0], _rotation(angle), atol=1e-5)  # frame = angle
        inside = balls_in_cavity(balls, center, angle, lo, hi)
        n_good, n_bad = (inside & ~bad).sum(1), (inside & bad).sum(1)
        A = count_factor(n_good, n_bad, target, cfg.weight_good, cfg.weight_bad)
        expected = eq5(A, n_good + n_bad, center, velocity, angle, cfg.goal, cfg.weights, cfg.min_balls_for_rest)
        reward = td["reward"].numpy()[:, 0]
        np.testing.assert_allclose(reward, expected, rtol=RTOL, atol=ATOL, err_msg=f"{name} step {t + 1}")
        m = {k: td["metrics", k].numpy()[:, 0] for k in task.metric_keys}
        np.testing.assert_array_equal(m["balls_in_spoon"], n_good + n_bad)
        if target:
            np.testing.assert_array_equal(m["good_in_spoon"], n_good)
            np.testing.assert_array_equal(m["bad_in_spoon"], n_bad)
            np.testing.assert_array_equal(m["success"], (n_good == n_balls - cfg.n_bad) & (n_bad == 0))
        for k, v in zip(rec, (reward, n_good, n_bad, center, velocity, angle)):
            rec[k].append(v)
    r = {k: np.array(v) for k, v in rec.items()}  # [T, B, ...]
    n_in = r["n_good"] + r["n_bad"]

    # the rollout visits the states each part of Eq. 5 is about
    assert ((n_in == 1) & (r["n_good"] == 1)).any(), "no step with one (good) ball in: the gate is never closed on a reward"
    assert (n_in >= 2).any(), "no step with two balls in: the gate is never open"
    assert (np.abs(r["angle"])[n_in >= 2] > 0.2).any(), "the spoon was never tilted with balls in it"
    if target:
        assert ((r["n_good"] >= 1) & (r["n_bad"] >= 1)).any(), "never a good and a bad ball in the spoon together"

    # each ablation of the formula misses the env's reward at some step
    w1, w2, w3 = cfg.weights
    gate, goal = cfg.min_balls_for_rest, cfg.goal
    A = count_factor(r["n_good"], r["n_bad"], target, cfg.weight_good, cfg.weight_bad)
    s = (r["center"], r["velocity"], r["angle"], goal)
    ablations = {
        "no goal term": eq5(A, n_in, *s, (0, w2, w3), gate),
        "goal term negated": eq5(A, n_in, *s, (-w1, w2, w3), gate),
        "no velocity term": eq5(A, n_in, *s, (w1, 0, w3), gate),
        "velocity term negated": eq5(A, n_in, *s, (w1, -w2, w3), gate),
        "no angle term": eq5(A, n_in, *s, (w1, w2, 0), gate),
        "angle term negated": eq5(A, n_in, *s, (w1, w2, -w3), gate),
        "no gate": eq5(A, n_in, *s, cfg.weights, 0),
        "gate at #in >= 3": eq5(A, n_in, *s, cfg.weights, 3),
        "unsquared norms (reference code)": (
            w1 * A * np.exp(-np.linalg.norm(np.asarray(goal) - r["center"], axis=-1))
            + np.where(n_in >= gate, w2 * A * np.exp(-0.5 * np.sum(r["velocity"] ** 2, -1))
                       + w3 * A * np.exp(-np.abs(r["angle"])), 0.0)),
    }
    if target:
        ablations.update({
            "bad balls counted as good": eq5(n_in * 1.0, n_in, *s, cfg.weights, gate),
            "bad balls not counted": eq5(cfg.weight_good * r["n_good"], n_in, *s, cfg.weights, gate),
            "w+ and w- swapped": eq5(count_factor(r["n_good"], r["n_bad"], True, cfg.weight_bad, cfg.weight_good),
                                     n_in, *s, cfg.weights, gate),
            "gate on good balls only": eq5(A, r["n_good"], *s, cfg.weights, gate),
        })
    else:
        ablations.update({
            "#in not squared": eq5(n_in * 1.0, n_in, *s, cfg.weights, gate),
            "#in^1.5 (reference code)": eq5(n_in**1.5, n_in, *s, cfg.weights, gate),
        })
    _assert_discriminates(r["reward"], ablations)


def _assert_discriminates(reward, ablations):
    """Every ablation differs from the env's reward by more than DISCRIMINATE at some step."""
    blind = [k for k, v in ablations.items() if np.abs(v - reward).max() <= DISCRIMINATE]
    assert not blind, f"the rollout cannot tell the env's reward from: {blind}"


# -- squeeze: balls latched in the net ----------------------------------------------------------


def net_box(cfg, floor):
    """The net's interior box (squeeze docstring): between the posts' inner faces
    (``net_center -+ net_width / 2``), above the bottom plate (``floor + net_thickness``),
    below the posts' top (``net_height``, absolute)."""
    return (np.array([cfg.net_center - cfg.net_width / 2, floor + cfg.net_thickness]),
            np.array([cfg.net_center + cfg.net_width / 2, cfg.net_height]))


def centres_in_box(positions, lo, hi):
    """``[B, n]`` bool: ball centre inside ``[lo, hi]`` (boundary included)."""
    return np.all((positions >= lo) & (positions <= hi), axis=-1)


def squeeze_reward(latched, bad):
    """Squeeze docstring, "Reward per step": balls in the net, or #good - #bad in the net
    (target variant, paper 5.1: "the number of good balls minus the number of bad balls")."""
    if bad is None:
        return latched.sum(1).astype(np.float64)
    return ((latched & ~bad).sum(1) - (latched & bad).sum(1)).astype(np.float64)


class LabelBlind:
    """The task as the squeeze heuristic sees it, without the bad-ball labels: it then squeezes and
    releases for every ball, so bad balls get into the net too (the target heuristic avoids them)."""

    bad_balls = None

    def __init__(self, task):
        self._task = task

    def __getattr__(self, name):
        return getattr(self._task, name)


#: heuristic steps after which balls have entered the net and some latched ones have left its box again
SQUEEZE_STEPS = 110


@pytest.mark.parametrize("name", ["squeeze_double_walls", "squeeze_single_wall", "squeeze_target_balls"])
def test_squeeze_reward_counts_the_balls_latched_in_the_net(name):
    """Every step of a heuristic rollout (2 envs, 110 steps, then a partial reset and 3 steps):
    the env's reward and metrics are the counts of a latch kept here from the ball positions."""
    env = make_env(name, num_envs=2, seed=0)
    task, cfg, solver = env.task, env.task.config, env.solver
    policy = make_heuristic(env)
    if cfg.target_balls:
        policy.task = LabelBlind(task)
    floor = env.layout.domain.interior_lo[1]
    assert floor == pytest.approx(0.046875)  # the docstring's tank floor at the small quality
    lo, hi = net_box(cfg, floor)
    # the physical net (the solver's colliders: left post, right post, bottom plate) bounds that box
    left, right, plate = env.layout.colliders
    np.testing.assert_allclose([left.hi[0], right.lo[0], plate.hi[1], left.hi[1], right.hi[1]],
                               [lo[0], hi[0], lo[1], hi[1], hi[1]], atol=1e-6)

    td = env.reset()
    bad = task.bad_balls  # None without targets
    if cfg.target_balls:
        assert (bad.sum(1) == cfg.n_bad).all()
    latched = centres_in_box(solver.body_state()["position"], lo, hi)  # the reset state is evaluated too
    assert not latched.any()  # balls start beside the net
    rec = {"reward": [], "latched": [], "now": []}

    def step_and_check(t):
        nonlocal td, latched
        td = env.step(policy(td))["next"]
        assert not td["metrics", "unstable"].any()
        now = centres_in_box(solver.body_state()["position"], lo, hi)
        latched = latched | now
        reward = td["reward"].numpy()[:, 0]
        np.testing.assert_array_equal(reward, squeeze_reward(latched, bad), err_msg=f"{name} step {t}")
        m = {k: td["metrics", k].numpy()[:, 0] for k in task.metric_keys}
        np.testing.assert_array_equal(m["balls_in_net"], latched.sum(1))
        if bad is not None:
            np.testing.assert_array_equal(m["good_in_net"], (latched & ~bad).sum(1))
            np.testing.assert_array_equal(m["bad_in_net"], (latched & bad).sum(1))
        for k, v in (("reward", reward), ("latched", latched.copy()), ("now", now)):
            rec[k].append(v)

    for t in range(1, SQUEEZE_STEPS + 1):
        step_and_check(t)
    r = {k: np.array(v) for k, v in rec.items()}
    assert (r["reward"] != 0).any(), "no ball entered the net"
    assert (r["latched"] & ~r["now"]).any(), "no latched ball left the net's box: the latch is untested"
    ablations = {"no latch (balls in the box now)": np.stack([squeeze_reward(now, bad) for now in r["now"]])}
    if bad is not None:
        assert (r["latched"] & bad).any() and (r["latched"] & ~bad).any(), "need good and bad balls in the net"
        ablations.update({
            "bad balls counted as good": r["latched"].sum(-1),
            "bad balls not counted": (r["latched"] & ~bad).sum(-1),
            "bad minus good": (r["latched"] & bad).sum(-1) - (r["latched"] & ~bad).sum(-1),
        })
    _assert_discriminates(r["reward"], ablations)

    # a partial reset (as a collector makes it) clears env 0's latch, and redraws its bad balls,
    # but keeps env 1's; a few more steps are checked against the latch kept here
    assert latched.any(axis=1).all(), "both envs need balls in the net before the partial reset"
    before = bad
    td = env.reset(td.clone().set("_reset", torch.tensor([[True], [False]])))
    latched[0] = centres_in_box(solver.body_state()["position"], lo, hi)[0]
    assert not latched[0].any()
    if bad is not None:
        bad = task.bad_balls
        np.testing.assert_array_equal(bad[1], before[1])
    for t in range(SQUEEZE_STEPS + 1, SQUEEZE_STEPS + 4):
        step_and_check(t)  # env 0 counts nothing, env 1 still counts its balls
