"""The ``private_grids`` CPU schedule: each env's particles split between threads, one grid copy
each. It must simulate what ``env_parallel`` simulates (up to float rounding), return leaving
fluid to the pool in the same order, leave its grid copies zeroed, and be deterministic."""

import numpy as np
import pytest

from fsc_torchrl.sim import Domain, FluidMaterial, MPMSolver, SceneBuilder, SolverConfig
from fsc_torchrl.sim.solver import LARGE_ENV_PARTICLES, resolve_schedule

from test_solver import mixed_scene, run, spoon_commands

FLUID = FluidMaterial(density=1.0, bulk_modulus=200.0)


def solver_for(layout, schedule, num_envs, **config):
    config = {"dt": 5e-4, "substeps": 10, "gravity": (0.0, -20.0), **config}
    return MPMSolver(layout, SolverConfig(schedule=schedule, **config), num_envs=num_envs)


def test_private_grids_agrees_with_env_parallel_on_fluid_body_driver_and_wall():
    layout, state = mixed_scene(11)
    other = mixed_scene(12)[1]
    results = {}
    for schedule in ("env_parallel", "private_grids"):
        s = solver_for(layout, schedule, num_envs=2)
        assert s.schedule == schedule
        s.reset([state, other])
        run(s, 4, spoon_commands(2))
        results[schedule] = s
    ref, priv = results["env_parallel"], results["private_grids"]
    assert priv.grid_copies == 2  # the split is exercised even with one test thread
    np.testing.assert_allclose(priv.particles(None)["x"], ref.particles(None)["x"], atol=1e-4)
    np.testing.assert_allclose(priv.body_state()["position"], ref.body_state()["position"], atol=1e-4)
    np.testing.assert_allclose(priv.driver_state()["center"], ref.driver_state()["center"], atol=1e-6)
    np.testing.assert_allclose(priv.wall_state()["position"], ref.wall_state()["position"], atol=1e-6)
    # the envs really moved, and differ from each other
    assert np.abs(priv.particles(0)["x"] - state.x).max() > 1e-3
    assert np.abs(priv.particles(0)["x"] - priv.particles(1)["x"]).max() > 1e-3
    # the copies are summed and zeroed every substep
    assert not priv.copy_m.to_numpy().any() and not priv.copy_v.to_numpy().any()


def spout_scene():
    """A fast 2D spout under an exit plane at y = 0.5: fluid leaves the region and is recycled."""
    sb = SceneBuilder(Domain((1.0, 1.0), dx=1 / 32), FLUID)
    sb.add_spout((0.5, 0.2), (0.0, 1.0), speed=4.0, radius=0.05)
    sb.reserve_fluid(300)
    sb.set_fluid_region((0.1, 0.1), (0.9, 0.5))
    return sb.build()


def test_private_grids_recycles_leaving_fluid_in_env_parallel_order():
    layout, state = spout_scene()
    results = {}
    for schedule in ("env_parallel", "private_grids"):
        s = solver_for(layout, schedule, num_envs=1, gravity=(0.0, 0.0))
        s.reset([state])
        for _ in range(30):  # 0.15 s: the jet reaches the exit plane after ~0.075 s
            s.step()
        results[schedule] = s
    ref, priv = results["env_parallel"], results["private_grids"]
    emitted = ref.spout_state()["emitted"][0, 0]
    active = ref.particles(0)["active"]
    assert active.sum() < emitted  # some fluid left and went back to the pool ...
    assert priv.spout_state()["emitted"][0, 0] == emitted
    # ... into the same slots: the pool's order, and with it which slot each new particle takes
    np.testing.assert_array_equal(priv.particles(0)["active"], active)
    np.testing.assert_array_equal(priv.p.free_top.to_numpy(), ref.p.free_top.to_numpy())
    top = int(ref.p.free_top.to_numpy()[0])
    np.testing.assert_array_equal(priv.p.free_stack.to_numpy()[0, :top], ref.p.free_stack.to_numpy()[0, :top])
    np.testing.assert_allclose(priv.particles(0)["x"][active], ref.particles(0)["x"][active], atol=1e-4)


def test_private_grids_is_deterministic_and_freezes_an_exploding_env():
    layout, state = mixed_scene(3)
    bad = mixed_scene(3)[1]
    bad.v = bad.v.copy()
    bad.v[np.flatnonzero(bad.active)[-1]] = [1e4, 0.0]  # far beyond instability_speed
    finals = []
    for _ in range(2):
        s = solver_for(layout, "private_grids", num_envs=2)
        s.reset([state, bad])
        run(s, 3, spoon_commands(2))
        finals.append(s.particles(None)["x"])
    np.testing.assert_array_equal(finals[0], finals[1])
    assert s.unstable.tolist() == [False, True]
    frozen = s.particles(1)["x"].copy()
    run(s, 1, spoon_commands(2))
    np.testing.assert_array_equal(s.particles(1)["x"], frozen)
    assert not s.copy_m.to_numpy().any()  # a frozen env leaves nothing in its copies
    s.reset([state], env_ids=[1])
    run(s, 3, spoon_commands(2))
    assert not s.unstable.any()
    np.testing.assert_array_equal(s.particles(1)["x"], finals[0][0])  # env 0's first three steps, bit for bit


def test_auto_schedule_and_private_grids_refusals():
    big, small = LARGE_ENV_PARTICLES, LARGE_ENV_PARTICLES - 1
    common = {"is_gpu": False, "coupling": "shared"}
    assert resolve_schedule("auto", num_envs=1, threads=2, capacity=big, **common) == "private_grids"
    assert resolve_schedule("auto", num_envs=2, threads=2, capacity=big, **common) == "env_parallel"
    assert resolve_schedule("auto", num_envs=1, threads=1, capacity=big, **common) == "env_parallel"
    assert resolve_schedule("auto", num_envs=1, threads=2, capacity=small, **common) == "env_parallel"
    assert resolve_schedule("auto", num_envs=1, threads=2, capacity=big, is_gpu=False,
                            coupling="two_phase") == "env_parallel"
    assert resolve_schedule("auto", num_envs=1, threads=None, capacity=big, is_gpu=True,
                            coupling="shared") == "particle_parallel"
    with pytest.raises(ValueError, match="rigid_coupling='shared'.*two_phase"):
        resolve_schedule("private_grids", num_envs=1, threads=2, capacity=big, is_gpu=False, coupling="two_phase")
    with pytest.raises(ValueError, match="CPU schedule"):
        resolve_schedule("private_grids", num_envs=1, threads=None, capacity=big, is_gpu=True, coupling="shared")
    layout, _ = mixed_scene(0)
    with pytest.raises(ValueError, match="private_grids.*two_phase"):
        solver_for(layout, "private_grids", num_envs=1, rigid_coupling="two_phase")
    with pytest.raises(ValueError, match="unknown schedule 'private'"):
        SolverConfig(schedule="private")
