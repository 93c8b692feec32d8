"""The 3D balance family (paper 5.3): shapes, spout kinematics, Eq. 6 reward and the sub-goal on
hand-built states, bad input, and the physics of a jet holding a body up."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from fsc_torchrl.envs import make_env, make_task
from fsc_torchrl.envs.balance import BalanceConfig, SpoutKinematics
from fsc_torchrl.envs.heuristics import BalanceHeuristic, make_heuristic
from fsc_torchrl.sim.scenes import BODY_SHAPES, BalanceScene, equal_volume_shape

BALANCE = ("balance_ball", "balance_double_ball", "balance_cube", "balance_cross", "balance_octahedron")


# -- scene -------------------------------------------------------------------------------------
@pytest.mark.parametrize("shape", BODY_SHAPES)
def test_every_shape_has_the_balls_volume_and_mass(shape):
    ball_volume = 4.0 / 3.0 * math.pi * 0.05**3
    assert equal_volume_shape(shape, 0.05, 0.04).volume(3) == pytest.approx(ball_volume, rel=1e-12)
    scene = BalanceScene(quality=1.0, body_shape=shape, body_centers=((0.75, 0.75, 0.32),))
    layout, state = scene.build(np.random.default_rng(0))
    (body,) = layout.bodies
    n = body.n_particles  # bodies come first in the particle arrays
    assert abs(n - 700) < 0.1 * 700  # close to the authors' 700 points
    mass = state.mass[:n].astype(np.float64).sum()
    assert mass == pytest.approx(4.0 * ball_volume, rel=1e-5)  # density x volume, whatever the count
    com = state.x[:n].astype(np.float64).mean(axis=0)
    np.testing.assert_allclose(com, (0.75, 0.75, 0.32), atol=1e-6)  # symmetric lattice, no jitter


def test_unknown_shape_lists_the_valid_ones():
    with pytest.raises(ValueError, match=r"unknown body shape 'sphere'; valid: \['ball', 'cube', 'cross'"):
        equal_volume_shape("sphere", 0.05, 0.04)
    with pytest.raises(ValueError, match=r"unknown shape 'torus'"):
        make_task("balance_ball", shape="torus")


def test_spawn_jitter_moves_bodies_in_x_and_z_only():
    task = make_task("balance_double_ball", spawn_jitter=0.02)
    for seed in range(3):
        layout, state = task.build_scene(np.random.default_rng(seed))
        for start, body, spawn in zip(layout.body_offsets, layout.bodies, task.config.spawn):
            com = state.x[start:start + body.n_particles].astype(np.float64).mean(axis=0)
            assert abs(com[1] - spawn[1]) < 1e-6
            assert np.all(np.abs(com[[0, 2]] - np.asarray(spawn)[[0, 2]]) <= 0.02 + 1e-6)


@pytest.mark.parametrize("options, message", [
    (dict(n_bodies=3), "n_bodies must be an integer in 1..2"),
    (dict(n_bodies=1.5), "n_bodies"),
    (dict(quality="huge"), "unknown quality 'huge'"),
    (dict(max_steps=0), "max_steps must be a positive integer, got 0"),
    (dict(accel_scales=(1600.0, -1.0, 2000.0)), "accel_scales must be 3 positive numbers"),
    (dict(angle_range=(2.2, 1.0)), "angle_range must be"),
    (dict(bounds=((0.6, 0.9, 0.12), (1.1, 0.85, 0.52))), "bounds must be"),
    (dict(initial_outflux=1.5), "initial_outflux must be in"),
    (dict(subgoal_radius=float("nan")), "subgoal_radius must be a finite number"),
])
def test_bad_config_names_the_value(options, message):
    with pytest.raises(ValueError, match=message):
        BalanceConfig(**options)


# -- spout kinematics ----------------------------------------------------------------------------
def test_spout_integrates_accelerations_over_the_substeps_and_clamps():
    cfg = BalanceConfig()
    sp = SpoutKinematics(2, (0.85, 0.08, 0.32), 1.5, 0.0)
    dt, n = 4e-4, 10
    action = np.array([[1.0, 0.0, 0.0, 1.0], [0.0, -1.0, 1.0, -1.0]])
    sp.advance(action, cfg, dt, n)
    # semi-implicit Euler from rest: v_k = k dt a, x = x0 + dt sum_k v_k = x0 + dt^2 a n(n+1)/2
    assert sp.rates[0, 0] == pytest.approx(n * dt * 1600.0)
    assert sp.center[0, 0] == pytest.approx(0.85 + dt**2 * 1600.0 * n * (n + 1) / 2)
    assert sp.center[1, 2] == pytest.approx(0.32 - dt**2 * 400.0 * n * (n + 1) / 2)
    assert sp.angle[1] == pytest.approx(1.5 + dt**2 * 2000.0 * n * (n + 1) / 2)
    np.testing.assert_allclose(sp.outflux, [1.0, 0.0])  # (a3 + 1) / 2
    np.testing.assert_allclose(sp.center[:, 1], 0.08)  # the spout stays on the floor
    # rates saturate at max_rates; a range's end clamps the pose and zeroes that rate
    for _ in range(50):
        sp.advance(action, cfg, dt, n)
    assert sp.center[0, 0] == pytest.approx(1.15) and sp.rates[0, 0] == 0.0
    assert sp.angle[1] == pytest.approx(2.2) and sp.rates[1, 2] == 0.0
    assert sp.center[1, 2] == pytest.approx(0.14)
    sp.reset([0])
    np.testing.assert_allclose(sp.center[0], (0.85, 0.08, 0.32))
    assert sp.rates[0].tolist() == [0.0, 0.0, 0.0] and sp.outflux[0] == 0.0
    assert sp.center[1, 2] == pytest.approx(0.14)  # env 1 untouched


# -- reward, sub-goal, termination on hand-built states --------------------------------------------
def _fake_solver(positions, velocities):
    p = np.asarray(positions, dtype=np.float32)
    return SimpleNamespace(num_envs=p.shape[0],
                           body_state=lambda: {"position": p, "velocity": np.asarray(velocities, dtype=np.float32)})


def test_reward_is_eq6_summed_over_bodies_and_omega_is_at_the_lower_body():
    task = make_task("balance_double_ball")
    cfg = task.config
    p = [[(0.70, 0.50, 0.30), (0.95, 0.60, 0.33)],  # body 0 lower
         [(0.80, 0.70, 0.32), (1.00, 0.40, 0.32)],  # body 1 lower
         [(0.75, 0.20, 0.32), (0.95, 0.55, 0.32)]]  # body 0 below the bound box
    v = [[(0.1, -0.5, 0.0), (0.0, 0.0, 0.0)], [(1.0, 0.0, 0.0), (0.0, 2.0, -1.0)], [(0.0, 0.0, 0.0)] * 2]
    solver = _fake_solver(p, v)
    task.on_reset(solver, np.arange(3), [None] * 3)
    task.spout.center[:] = [(0.72, 0.08, 0.31), (0.80, 0.08, 0.32), (0.95, 0.08, 0.32)]
    out = task.evaluate(solver, np.array([1, 1, 1]))  # the first step: episode means = this step's values
    targets = np.array([(0.75, 0.55, 0.32), (0.95, 0.55, 0.32)])
    for b in range(3):
        expected = 0.0
        for j in range(2):
            d2 = np.sum((targets[j] - np.asarray(p[b][j])) ** 2)
            out_of_box = b == 2 and j == 0
            expected += 0.25 * np.exp(-30.0 * d2) + 0.15 * np.exp(-1.0 * np.sum(np.square(v[b][j]))) - 2.5 * out_of_box
        assert out.reward[b] == pytest.approx(expected, rel=1e-5), b
    assert out.terminated.tolist() == [False, False, True]
    assert out.metrics["bound_hit"].tolist() == [False, False, True]
    # Omega: the spout within 0.05 m of the LOWER body in x-z
    # env 0: lower body 0, distance hypot(0.02, 0.01) < 0.05 -> in; env 1: lower body 1 at x 1.00,
    # spout at 0.80 -> out (though it is right under body 0); env 2: lower body 0 at x 0.75 -> out
    assert out.metrics["in_subgoal"].tolist() == [True, False, False]
    np.testing.assert_allclose(out.subgoal_reward, [cfg.subgoal_reward, 0.0, 0.0])
    np.testing.assert_allclose(out.metrics["spout_distance"][:2], [math.hypot(0.02, 0.01), 0.20], rtol=1e-5)
    # the observation's blocks: positions, 0.1 x velocities, targets p*, the spout
    obs = out.observation
    np.testing.assert_allclose(obs[1, 0:6], np.ravel(p[1]), rtol=1e-6)
    np.testing.assert_allclose(obs[1, 6:12], 0.1 * np.ravel(v[1]), rtol=1e-6)
    np.testing.assert_allclose(obs[1, 12:18], targets.ravel(), rtol=1e-6)
    np.testing.assert_allclose(obs[1, 18:21], (0.80, 0.08, 0.32), rtol=1e-6)


def test_episode_means_count_each_step_once():
    task = make_task("balance_ball")
    p = np.array([[[0.75, 0.45, 0.32]]], dtype=np.float32)  # the fake solver reads this array live
    solver = _fake_solver(p, np.zeros((1, 1, 3)))
    task.on_reset(solver, np.arange(1), [None])
    assert task.evaluate(solver, np.array([0])).metrics["height_error"][0] == pytest.approx(0.10, rel=1e-5)
    task.evaluate(solver, np.array([1]))
    p[0, 0, 1] = 0.55  # error 0 at step 2, evaluated twice (a partial reset of another env re-evaluates)
    task.evaluate(solver, np.array([2]))
    out = task.evaluate(solver, np.array([2]))
    assert out.metrics["height_error"][0] == pytest.approx(0.05, rel=1e-4)  # (0.1 + 0) / 2
    assert out.metrics["keep_time"][0] == 2


# -- the simulator: a jet holds a body up; partial resets ---------------------------------------------
@pytest.fixture(scope="module")
def ball_env():
    return make_env("balance_ball", num_envs=2, seed=3)  # tests/test_envs.py's batch: compiled once


def _keep_times(env, policy, steps):
    td = env.reset()
    alive = np.ones(env.num_envs, dtype=bool)
    keep = np.zeros(env.num_envs, dtype=np.int64)
    for _ in range(steps):
        td = env.step(policy(td))["next"]
        keep += alive
        alive &= ~td["done"].reshape(-1).numpy()
        if not alive.any():
            break
    return keep


def test_the_jet_holds_the_ball_up_and_a_closed_spout_lets_it_fall(ball_env):
    closed = lambda td: td.set("action", torch.tensor([[0.0, 0.0, 0.0, -1.0]]).expand(ball_env.num_envs, 4).clone())
    fall = _keep_times(ball_env, closed, 200)
    # free fall from y 0.75 to the bound at 0.25 under g = 60: sqrt(2 x 0.5 / 60) s = 32 steps of 4 ms
    assert np.all((fall >= 28) & (fall <= 40)), fall
    assert ball_env.solver.spout_state()["emitted"].sum() == 0  # a closed spout emits nothing
    held = _keep_times(ball_env, make_heuristic(ball_env), 200)
    assert isinstance(make_heuristic(ball_env), BalanceHeuristic)
    assert np.all(held == 200), held  # the heuristic keeps the ball up for the whole window
    assert ball_env.solver.spout_state()["emitted"].min() > 0


@pytest.mark.slow
def test_the_coupling_is_an_env_option():
    """env.rigid_coupling reaches the solver. (two_phase's draft is the better one in the flotation
    check, but at small quality its jet does not hold the ball: the heuristic kept it 42 and 46
    of 150 steps against 150 with shared, so the tasks keep shared.)"""
    env = make_env("balance_ball", num_envs=2, seed=3, rigid_coupling="two_phase")
    assert env.solver.describe()["rigid_coupling"] == "two_phase"
    td = env.reset()
    for _ in range(3):
        td = env.step(make_heuristic(env)(td))["next"]
    assert torch.isfinite(td["observation"]).all()
    with pytest.raises(ValueError, match="unknown rigid_coupling 'mixed'"):
        make_env("balance_ball", num_envs=1, seed=0, rigid_coupling="mixed")


def test_partial_reset_restores_the_spout_of_those_envs_only(ball_env):
    td = ball_env.reset()
    action = torch.tensor([[1.0, 1.0, 1.0, 1.0]]).expand(ball_env.num_envs, 4).clone()
    for _ in range(3):
        td = ball_env.step(td.set("action", action))["next"]
    moved = ball_env.task.spout.center.copy()
    reset = torch.tensor([[True], [False]])
    td = ball_env.reset(td.set("_reset", reset))
    spout = ball_env.task.spout
    np.testing.assert_allclose(spout.center[0], ball_env.task.scene.spout_center)
    np.testing.assert_allclose(spout.center[1:], moved[1:])
    assert ball_env.steps.tolist() == [0, 3]
    np.testing.assert_allclose(td["observation"][0, 9:12].numpy(), ball_env.task.scene.spout_center, rtol=1e-6)


# -- evaluation: Table 3's columns and the shape transfer ----------------------------------------------
def test_balance_tables_report_keep_time_and_the_episode_means():
    from fsc_torchrl.training.evaluation import EvalResult
    from fsc_torchrl.training.tables import paper_metrics

    result = EvalResult(returns=np.array([10.0, 30.0]), lengths=np.array([1000, 400]),
                        metrics={"keep_time": np.array([1000.0, 400.0]), "height_error": np.array([0.02, 0.06]),
                                 "spout_distance": np.array([0.01, 0.03]), "bound_hit": np.array([0.0, 1.0])})
    stats = paper_metrics("balance_cube", result)
    assert list(stats) == ["Keep Time", "Height Err. m", "Spout Dist. m", "Reward"]
    assert stats["Keep Time"] == {"mean": 700.0, "std": 300.0}
    assert stats["Height Err. m"]["mean"] == pytest.approx(0.04) and stats["Reward"]["mean"] == 20.0


def test_evaluate_runs_a_ball_policy_on_another_shape():
    """recipes/evaluate.py env.shape=<shape>: the run's env with another body (Table 3)."""
    from pathlib import Path

    from omegaconf import OmegaConf

    from fsc_torchrl.training.environment import fluid_env
    from fsc_torchrl.training.policy_eval import build_setup

    cfg = OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "evaluate.yaml")
    cfg.pop("defaults")
    cfg.pop("hydra")
    cfg.merge_with({"policy": "heuristic", "env_name": "balance_ball", "episodes": 2, "num_envs": 2,
                    "env": {"shape": "cube"}, "video": False, "fast_compile": True})
    setup = build_setup(cfg)
    task = fluid_env(setup.env).task
    assert task.config.shape == "cube" and setup.run_cfg.env_name == "balance_ball"
    assert task.scene.shape == equal_volume_shape("cube", 0.05, 0.04)
    cfg.env.shape = "torus"
    with pytest.raises(ValueError, match="unknown shape 'torus'"):
        build_setup(cfg)


@pytest.mark.parametrize("name", BALANCE)
def test_every_balance_task_names_its_qualities_heuristic_and_observation(name):
    from fsc_torchrl.envs.balance import QUALITIES
    from fsc_torchrl.envs.heuristics import HEURISTICS

    task = make_task(name)
    n = 2 if name == "balance_double_ball" else 1
    assert task.n_bodies == n and task.scene.body_shape == ("ball" if "ball" in name else name.split("_")[1])
    assert dict(type(task).QUALITIES) == QUALITIES and task.heuristic_name in HEURISTICS and task.defines_subgoal
    assert task.observation_layout.names == ("body_positions", "body_velocities", "targets", "spout")
    assert task.observation_dim == 9 * n + 8 and task.action_dim == 4
