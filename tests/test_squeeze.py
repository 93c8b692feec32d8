"""Squeeze envs (paper 5.1): specs, floating balls, the latched net, action checks, configs."""

import numpy as np
import pytest
import torch

from fsc_torchrl.envs import make_task
from fsc_torchrl.envs.base import FluidSolidEnv
from fsc_torchrl.envs.squeeze import SqueezeConfig, SqueezeTask

VARIANTS = {
    "squeeze_double_walls": dict(),
    "squeeze_single_wall": dict(single_wall=True, max_steps=500, left_wall_limits=(0.06, 0.40), net_width=0.14),
    "squeeze_target_balls": dict(target_balls=True, n_bad=2),
}

_ENVS = {}


def make(variant: str, num_envs: int, seed: int = 0) -> FluidSolidEnv:
    """One env per (variant, num_envs), built once per test session (kernels compile per solver)."""
    key = (variant, num_envs)
    if key not in _ENVS:
        _ENVS[key] = FluidSolidEnv(SqueezeTask(SqueezeConfig(quality="small", **VARIANTS[variant])),
                                   num_envs=num_envs, seed=seed)
    return _ENVS[key]


def zero_step(env, td):
    td["action"] = torch.zeros(env.num_envs, env.task.action_dim)
    return env.step(td)["next"]


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_observation_blocks(variant):  # check_env_specs: tests/test_envs.py
    task = make_task(variant)
    expected = {"squeeze_double_walls": 24, "squeeze_single_wall": 22, "squeeze_target_balls": 29}[variant]
    assert task.observation_dim == expected
    widths = {"walls": 2 * task.action_dim, "ball_positions": 10, "ball_velocities": 10}
    if variant == "squeeze_target_balls":
        widths["bad_balls"] = 5
    assert {b.name: b.width for b in task.observation_layout.blocks} == widths
    assert task.action_dim == (1 if variant == "squeeze_single_wall" else 2)
    assert task.max_steps == (500 if variant == "squeeze_single_wall" else 300)
    keys = set(task.metric_keys)
    assert "balls_in_net" in keys
    assert ({"good_in_net", "bad_in_net"} <= keys) == (variant == "squeeze_target_balls")


def test_zero_action_balls_float_and_nothing_leaves():
    env = make("squeeze_double_walls", 3)
    td = env.reset()
    cfg = env.task.config
    for _ in range(50):
        td = zero_step(env, td)
    assert not env.solver.unstable.any()
    y = env.solver.body_state()["position"][..., 1]
    surface = env.task.scene.floor + cfg.fluid_depth
    assert (y > surface - 3 * cfg.ball_radius).all() and (y < cfg.net_height).all(), y  # afloat, outside
    assert (td["metrics", "balls_in_net"] == 0).all()
    assert (td["reward"] == 0).all()
    for b in range(env.num_envs):
        p = env.solver.particles(b)
        x = p["x"][p["active"]]
        assert np.isfinite(x).all() and (x > 0).all() and (x < 1).all()
    walls = env.solver.wall_state()["position"]
    np.testing.assert_allclose(walls, np.tile([cfg.left_wall_limits[0], cfg.right_wall_limits[1]], (3, 1)))
    obs = td["observation"]
    assert torch.isfinite(obs).all()
    np.testing.assert_allclose(obs[:, [0, 2]].numpy(), walls, atol=1e-6)  # d = [x_l, v_l, x_r, v_r]


class _DropTask(SqueezeTask):
    """Ball 0 starts in the air above the net's opening."""

    def build_scene(self, rng):
        layout, state = super().build_scene(rng)
        n = layout.bodies[0].n_particles
        x = state.x[:n]
        state.x[:n] = x - x.mean(0) + np.array([self.scene.net_center, 0.40], dtype=np.float32)
        return layout, state


def test_ball_dropped_above_the_net_is_counted_and_stays_counted():
    env = FluidSolidEnv(_DropTask(SqueezeConfig()), num_envs=1, seed=1)
    td = env.reset()
    assert td["metrics", "balls_in_net"].item() == 0
    (lo_x, _), (hi_x, top) = env.task.scene.net_interior
    counts = []
    for _ in range(40):
        td = zero_step(env, td)
        counts.append(td["metrics", "balls_in_net"].item())
    assert counts[-1] == 1 and td["reward"].item() == 1.0
    assert all(c >= 1 for c in counts[counts.index(1):])
    p = env.solver.body_state()["position"][0, 0]
    assert lo_x < p[0] < hi_x and p[1] < top  # floating inside the net
    # squeezing raises the level in the net too; the ball stays counted whatever it does
    for _ in range(30):
        td["action"] = torch.tensor([[1.0, -1.0]])
        td = env.step(td)["next"]
        assert td["metrics", "balls_in_net"].item() == 1
    assert env.task.in_net[0].tolist() == [True, False, False, False, False]
    td = env.reset()  # the latch is cleared on reset
    assert td["metrics", "balls_in_net"].item() == 0


def test_target_balls_bad_vector_redrawn_per_reset():
    env = make("squeeze_target_balls", 3)
    draws = []
    for _ in range(3):
        td = env.reset()
        c = td["observation"][:, env.task.observation_layout.slice("bad_balls")].numpy()
        assert set(np.unique(c)) <= {0.0, 1.0} and (c.sum(1) == 2).all()
        np.testing.assert_array_equal(c.astype(bool), env.task.bad_balls)
        env.task.bad_balls[:] = False  # a copy: the task's draw is untouched
        np.testing.assert_array_equal(c.astype(bool), env.task.bad_balls)
        draws.append(c)
    assert any(not np.array_equal(draws[0], d) for d in draws[1:])
    td = zero_step(env, td)
    m = td["metrics"]
    np.testing.assert_allclose(td["reward"], m["good_in_net"] - m["bad_in_net"])
    np.testing.assert_allclose(m["balls_in_net"], m["good_in_net"] + m["bad_in_net"])


def test_wrong_action_shape_raises():
    for variant, n in [("squeeze_double_walls", 3), ("squeeze_single_wall", 1)]:
        env = make(variant, n)
        td = env.reset()
        a = env.task.action_dim
        for shape in [(n, a + 1), (n, a, 1), (n,)]:  # (td's batch dim must match)
            td["action"] = torch.zeros(shape)
            with pytest.raises(ValueError, match="action must have shape"):
                env.step(td)
        with pytest.raises(ValueError, match="action must have shape"):
            env.task.wall_commands(np.zeros((n, a + 1)))
    env = make("squeeze_double_walls", 3)
    np.testing.assert_allclose(env.task.wall_commands(np.array([[2.0, -0.5]] * 3)),
                               [[30.0, -15.0]] * 3)  # clipped to [-1, 1], x accel_scale


@pytest.mark.parametrize("bad, match", [
    (dict(quality="huge"), "quality"),
    (dict(left_wall_limits=(0.06, 0.40)), "left_wall_limits"),  # reaches the double-wall net
    (dict(right_wall_limits=(0.9, 0.8)), "right_wall_limits"),
    (dict(target_balls=True, n_bad=5), "n_bad"),
    (dict(target_balls=True, single_wall=True), "target_balls"),
    (dict(max_steps=0), "max_steps"),
    (dict(max_speed=0.0), "max_speed"),
    (dict(net_height=0.05), "net_height"),
    (dict(ball_density=-1.0), "ball_density"),
    (dict(n_balls=40), "no room"),
])
def test_config_validation_names_the_bad_value(bad, match):
    with pytest.raises(ValueError, match=match):
        SqueezeTask(SqueezeConfig(**bad))


def test_heuristic_beats_random_on_single_wall():
    from fsc_torchrl.envs.heuristics import SqueezeHeuristic

    env = FluidSolidEnv(SqueezeTask(SqueezeConfig(**VARIANTS["squeeze_single_wall"])), num_envs=4, seed=0)
    returns = {}
    for policy in ("heuristic", "random"):
        td, rng, ret = env.reset(), np.random.default_rng(0), np.zeros(4)
        for _ in range(150):
            a = SqueezeHeuristic(env).actions() if policy == "heuristic" else rng.uniform(-1, 1, (4, 1))
            td["action"] = torch.as_tensor(a, dtype=torch.float32)
            td = env.step(td)["next"]
            ret += td["reward"].squeeze(-1).numpy()
        returns[policy] = ret.mean()
    assert not env.solver.unstable.any()
    assert returns["heuristic"] > 2 * returns["random"] + 50, returns
