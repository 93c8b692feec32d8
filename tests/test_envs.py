"""The batched TorchRL env over the scoop tasks: specs, partial resets, collection, errors."""

import numpy as np
import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import RandomPolicy, check_env_specs

from fsc_torchrl.envs import ENVS, FluidSolidEnv, env_config, make_env, make_task
from fsc_torchrl.envs.scoop import ScoopConfig, ScoopTask
from fsc_torchrl.sim.materials import Material

SCOOP = ("scoop_balls", "scoop_target_balls")


SMALL_FIELDS = {"scoop": (2, 64, 64), "squeeze": (2, 64, 64), "balance": (3, 40, 24, 16),  # the small grids
                "transport": (3, 40, 24, 16), "music": (3, 40, 24, 16)}
SPOUT_FAMILY = ("balance", "transport", "music")  # the 3D tasks


# one batch size per env (an env compiles its kernels for ~10 s per batch size; the gymnasium
# test runs batch 1): 3 for the 2D envs, 2 for the 3D envs (tests/test_balance.py's env,
# which then reuses the compiled kernels)
@pytest.mark.parametrize("name, num_envs", [(name, 2 if env_config(name)["task"] in SPOUT_FAMILY else 3)
                                            for name in ENVS])
def test_check_env_specs(name, num_envs):
    """Every registered env (a new task gets this check by being in ENVS)."""
    env = make_env(name, num_envs=num_envs, seed=0)
    check_env_specs(env, seed=0)
    td = env.reset()
    assert td["observation"].shape == (num_envs, env.task.observation_dim)
    assert td["fluid_velocity"].shape == (num_envs, *SMALL_FIELDS[env_config(name)["task"]])


def test_unknown_names_and_options_list_the_valid_ones():
    with pytest.raises(ValueError, match="scoop_balls"):
        make_env("scoop_marbles")
    with pytest.raises(ValueError, match="quality"):
        make_env("scoop_balls", qualty="paper")
    with pytest.raises(ValueError, match="unknown quality"):
        make_env("scoop_balls", quality="huge")
    with pytest.raises(ValueError, match="unknown rigid_coupling 'mixed'"):
        make_env("squeeze_single_wall", rigid_coupling="mixed")
    assert set(SCOOP) <= set(ENVS)


@pytest.fixture(scope="module")
def env3():
    return make_env("scoop_balls", num_envs=3, seed=1)


def test_bad_actions_raise_or_clip(env3):
    env3.reset()
    with pytest.raises(ValueError, match="shape"):
        env3.step(env3.reset().set("action", torch.zeros(3, 2)))
    bad = torch.zeros(3, 3)
    bad[1, 2] = float("nan")
    with pytest.raises(ValueError, match=r"non-finite action for envs \[1\]"):
        env3.step(env3.reset().set("action", bad))
    # out-of-bounds actions are clipped to [-1, 1]: same result as the clipped action
    results = []
    for action in (torch.full((3, 3), 5.0), torch.ones(3, 3)):
        env3.set_seed(3)
        td = env3.reset()
        results.append(env3.step(td.set("action", action))["next", "observation"])
    torch.testing.assert_close(results[0], results[1])


def test_partial_reset_keeps_other_envs(env3):
    env3.set_seed(5)
    td = env3.reset()
    for _ in range(3):
        td = env3.step(td.set("action", torch.rand(3, 3) * 2 - 1))["next"]
    before = td["observation"].clone()
    bodies_before = env3.solver.body_state()["position"].copy()
    mask = torch.tensor([[False], [True], [False]])
    after = env3.reset(td.clone().set("_reset", mask))  # as a collector calls it
    torch.testing.assert_close(after["observation"][[0, 2]], before[[0, 2]])
    assert not torch.equal(after["observation"][1], before[1])
    assert env3.steps.tolist() == [3, 0, 3]
    # the simulation of envs 0 and 2 was not touched, and what _reset reports for them is their state
    bodies_after = env3.solver.body_state()["position"]
    np.testing.assert_array_equal(bodies_after[[0, 2]], bodies_before[[0, 2]])
    own = env3._reset(td.clone().set("_reset", torch.zeros(3, 1, dtype=torch.bool)))
    torch.testing.assert_close(own["observation"][[0, 2]], before[[0, 2]])


def test_same_seed_same_episode_start(env3):
    env3.set_seed(11)
    a = env3.reset()["observation"]
    env3.set_seed(11)
    b = env3.reset()["observation"]
    torch.testing.assert_close(a, b)
    assert not torch.equal(a[0], a[1])  # each env draws its own initial state


class _StaggeredScoop(ScoopTask):
    """Env b's episode terminates after 2 + b steps: episodes of a batch end at different times."""

    def evaluate(self, solver, steps):
        out = super().evaluate(solver, steps)
        out.terminated = steps >= 2 + np.arange(solver.num_envs)
        return out


def test_collector_runs_batch_with_episodes_ending_at_different_times():
    env = FluidSolidEnv(_StaggeredScoop(ScoopConfig()), num_envs=3, seed=0)
    collector = Collector(env, RandomPolicy(env.action_spec), frames_per_batch=18, total_frames=18)
    batch = next(iter(collector))
    collector.shutdown()
    assert batch.shape == (3, 6)
    done = batch["next", "done"].squeeze(-1)
    # env 0 ends every 2 steps, env 1 every 3, env 2 every 4
    assert done[0].tolist() == [False, True] * 3
    assert done[1].tolist() == [False, False, True] * 2
    assert done[2].tolist() == [False, False, False, True, False, False]
    assert not batch["next", "truncated"].any()


@pytest.fixture(scope="module")
def zero_action_run():
    env = make_env("scoop_balls", num_envs=2, seed=2)
    td = env.reset()
    heights = []
    for _ in range(60):
        td = env.step(td.set("action", torch.zeros(2, 3)))["next"]
        heights.append(env.solver.body_state()["position"][..., 1])
    return env, td, np.array(heights)


def test_zero_action_nothing_leaves_the_domain(zero_action_run):
    env, td, _ = zero_action_run
    pos = env.solver.body_state()["position"]
    lo, hi = env.layout.domain.interior_lo, env.layout.domain.interior_hi
    assert (pos > np.array(lo) - 1e-3).all() and (pos < np.array(hi) + 1e-3).all()
    assert not td["metrics", "unstable"].any()
    for e in range(2):
        p = env.solver.particles(e)
        x = p["x"][p["active"]]
        assert (x >= np.array(env.layout.domain.hold_lo) - 1e-6).all()
        assert (x <= np.array(env.layout.domain.hold_hi) + 1e-6).all()
        assert p["active"].sum() == env.layout.capacity  # no particle lost


def _local_depths(solver, env_id):
    """Depth (m) of each ball's centre below the fluid surface above it (the highest fluid
    particles within 3 cm along x)."""
    p = solver.particles(env_id)
    fluid = p["x"][p["active"] & (p["mat"] == int(Material.FLUID))]
    depths = []
    for ball in solver.body_state()["position"][env_id]:
        column = fluid[np.abs(fluid[:, 0] - ball[0]) < 0.03, 1]
        depths.append(np.percentile(column, 99) - ball[1])
    return np.array(depths)


@pytest.mark.parametrize("coupling", ["shared", "two_phase"])
def test_balls_rise_and_float_in_fluid_at_rest(coupling):
    """Zero action is no calm test in scoop: the spoon starts diving at 3 m/s (as in the
    reference) and keeps bouncing through the tank, and the slabs start at up to 2 m/s. So
    here the fluid starts at rest and a PD action keeps the spoon above it: the balls, which
    start between the slabs (the upper one falls onto them), must rise to the surface (with
    either ball-fluid coupling)."""
    n = 4
    env = make_env("scoop_balls", num_envs=n, seed=0, slab_speed=0.0, rigid_coupling=coupling)
    assert env.solver.describe()["rigid_coupling"] == coupling
    td = env.reset()
    scene = env.task.scene
    for _ in range(150):
        spoon = env.solver.driver_state()
        c, v = spoon["center"][:, 0], spoon["velocity"][:, 0]
        hover = np.stack([c[:, 0], np.full(n, 0.9)], axis=1)  # spoon centre held at y = 0.9 m
        accel = 60.0 * (hover - c) - 12.0 * v
        action = np.concatenate([accel / scene.accel_scale, np.zeros((n, 1))], axis=1).clip(-1, 1)
        td = env.step(td.set("action", torch.as_tensor(action, dtype=torch.float32)))["next"]
    depths = np.concatenate([_local_depths(env.solver, b) for b in range(n)])
    heights = env.solver.body_state()["position"][..., 1]
    radius = scene.ball_radius
    # floating at density ratio 0.56 puts the centre ~0.1 r below the surface; the tank still
    # sloshes from the falling slab, so allow the median 2.5 r and the deepest ball 8 r
    assert np.median(depths) < 2.5 * radius, depths
    assert depths.max() < 8 * radius, depths
    assert heights.min() > 0.35, heights  # all rose from 0.33 (the surface settles near 0.5)
    assert not td["metrics", "unstable"].any()


@pytest.mark.parametrize("name, moving", [("scoop_balls", True), ("scoop_target_balls", False)])
def test_scoop_fluid_starts_as_in_the_reference(name, moving):
    """The slabs start at U[-2, 2] m/s in scoop balls and at rest in scoop target balls (A.2/A.3)."""
    assert ScoopConfig(target_balls=not moving).slab_speed == (2.0 if moving else 0.0)
    env = make_env(name, num_envs=2, seed=0)
    env.reset()
    for b in range(2):
        p = env.solver.particles(b)
        speed = np.abs(p["v"][p["active"] & (p["mat"] == int(Material.FLUID))][:, 0])
        assert (speed.max() > 0.01) == moving, speed.max()


def test_spoon_reward_counts_balls_in_the_cavity():
    task = make_task("scoop_balls")
    env = FluidSolidEnv(task, num_envs=1, seed=0)
    env.reset()
    # put ball 0 in the cavity of the spoon by hand: reward follows Eq. 5 for #in = 1
    spoon = env.solver.driver_state()
    (lo, hi) = task.scene.spoon.cavity
    inside_local = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2])
    world = spoon["center"][0, 0] + spoon["rotation"][0, 0] @ inside_local
    balls = env.solver.body_state()["position"].copy()
    balls[0, 0] = world
    inside = task.balls_in_spoon(_FakeSolver(env.solver, balls))
    assert inside[0].tolist() == [True, False, False, False, False]


class _FakeSolver:
    """The solver with ball positions replaced (for the geometric in-spoon test)."""

    def __init__(self, solver, positions):
        self._solver, self._positions = solver, positions

    def body_state(self):
        return {**self._solver.body_state(), "position": self._positions}

    def driver_state(self):
        return self._solver.driver_state()


def test_render_frames(env3):
    env3.reset()
    frames = env3.render(64)
    assert frames.shape == (3, 64, 64, 3) and frames.dtype == torch.uint8


def test_rollout_recipe_writes_a_gif(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    repo = Path(__file__).resolve().parents[1]
    out = tmp_path / "roll.gif"
    res = subprocess.run([sys.executable, str(repo / "recipes" / "rollout.py"), "env=scoop_balls", "policy=heuristic",
                          "steps=4", "every=1", "width=64", f"out={out}"], capture_output=True, text=True, cwd=tmp_path,
                         timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "return" in res.stdout
    import imageio.v2 as imageio
    frames = imageio.mimread(out)
    assert len(frames) == 5 and frames[0].shape[:2] == (64, 64)


def test_pixel_render_transform_records_frames(env3):
    from torchrl.envs import TransformedEnv
    from torchrl.record import PixelRenderTransform

    env = TransformedEnv(env3, PixelRenderTransform(width=64))
    td = env.rollout(2)
    assert td["pixels"].shape == (3, 2, 64, 64, 3) and td["pixels"].dtype == torch.uint8
