"""Sorting a fluid pool by grid cell (``SolverConfig.sort_every``): the same particles, in cell
order, a consistent pool of free slots, the same physics, and each env on its own clock."""

import numpy as np
import pytest

from fsc_torchrl.sim import MPMSolver, SolverConfig
from fsc_torchrl.sim.solver import AUTO_SORT_EVERY, LARGE_ENV_PARTICLES

from test_private_grids import spout_scene
from test_solver import mixed_scene, run, spoon_commands

CONFIG = {"dt": 5e-4, "substeps": 10, "gravity": (0.0, 0.0)}


def spout_solver(sort_every, num_envs=1):
    layout, state = spout_scene()
    s = MPMSolver(layout, SolverConfig(sort_every=sort_every, **CONFIG), num_envs=num_envs)
    s.reset([state] * num_envs)
    return s, layout


def rows(p, idx):
    """The particles ``idx`` as sortable rows (position, velocity, J, mass, material)."""
    return np.concatenate([p["x"][idx], p["v"][idx], p["J"][idx, None], p["mass"][idx, None],
                           p["mat"][idx, None].astype(np.float32)], axis=1)


def cell_order(x, layout):
    cell = np.floor(x / layout.domain.dx).astype(int)
    return cell[:, 0] * layout.domain.res[1] + cell[:, 1]


def test_sort_pool_reorders_the_same_particles_by_cell_and_rebuilds_the_free_pool():
    s, layout = spout_solver(1000)  # scratch allocated, no automatic sort within the test
    for _ in range(30):  # fluid has left through the exit plane and its slots were reused
        s.step()
    fs = layout.free_start
    before = s.particles(0)
    active_before = np.flatnonzero(before["active"][fs:]) + fs
    assert np.any(np.diff(cell_order(before["x"][active_before], layout)) < 0)  # not in cell order yet
    s.p.sort_pool(np.array([0]))
    after = s.particles(0)
    n_active = len(active_before)
    assert after["active"][fs:fs + n_active].all() and not after["active"][fs + n_active:].any()  # active first
    # the same particles (as a set of rows)
    key = lambda r: r[np.lexsort(r.T[::-1])]
    np.testing.assert_array_equal(key(rows(after, np.arange(fs, fs + n_active))), key(rows(before, active_before)))
    # in cell order
    assert np.all(np.diff(cell_order(after["x"][fs:fs + n_active], layout)) >= 0)
    # the pool of free slots is exactly the inactive slots, lowest on top
    top = int(s.p.free_top.to_numpy()[0])
    stack = s.p.free_stack.to_numpy()[0, :top]
    assert top == layout.capacity - fs - n_active
    assert sorted(stack) == list(range(fs + n_active, layout.capacity)) and stack[-1] == fs + n_active


def test_sorting_changes_float_sums_not_the_physics():
    results = {}
    for sort_every in (0, 3):
        s, layout = spout_solver(sort_every)
        for _ in range(30):
            s.step()
        results[sort_every] = s
    plain, sorted_ = results[0].particles(0), results[3].particles(0)
    assert plain["active"].sum() == sorted_["active"].sum()  # the same fluid left and came back
    assert results[0].spout_state()["emitted"][0, 0] == results[3].spout_state()["emitted"][0, 0]
    fs = layout.free_start
    key = lambda r: r[np.lexsort(np.round(r.T[::-1], 3))]
    a, b = key(plain["x"][fs:][plain["active"][fs:]]), key(sorted_["x"][fs:][sorted_["active"][fs:]])
    assert np.abs(a.mean(0) - b.mean(0)).max() < 1e-4  # the jet's centre of mass agrees
    assert np.abs(np.sort(a[:, 1]) - np.sort(b[:, 1])).max() < 5e-3  # and its height profile


def test_each_env_sorts_on_its_own_clock():
    """A batch env reset mid-run is sorted on its own step count: it follows a single env run
    from the same state bit for bit (env_parallel envs are independent)."""
    layout, state = mixed_scene(5)
    config = SolverConfig(dt=5e-4, substeps=10, gravity=(0.0, -20.0), schedule="env_parallel", sort_every=2)
    batch = MPMSolver(layout, config, num_envs=2)
    batch.reset([state, mixed_scene(6)[1]])
    run(batch, 3, spoon_commands(2))
    batch.reset([state], env_ids=[1])
    run(batch, 5, spoon_commands(2))  # env 1: steps 1..5 since its reset, sorted after its steps 2 and 4
    single = MPMSolver(layout, config, num_envs=1)
    single.reset([state])
    run(single, 5, spoon_commands(1))
    np.testing.assert_array_equal(batch.particles(1)["x"], single.particles(0)["x"])
    assert list(batch.steps) == [8, 5]


def test_sort_every_auto_and_bad_values():
    small_layout, _ = mixed_scene(0)
    assert small_layout.capacity < LARGE_ENV_PARTICLES
    unsorted = MPMSolver(small_layout, SolverConfig())
    assert unsorted.describe()["sort_every"] == 0
    with pytest.raises(RuntimeError, match="sortable"):  # no scratch was allocated
        unsorted.p.sort_pool(np.array([0]))
    assert MPMSolver(small_layout, SolverConfig(sort_every=7)).describe()["sort_every"] == 7
    from fsc_torchrl.sim import SceneBuilder, Domain, FluidMaterial

    sb = SceneBuilder(Domain((1.0, 1.0), dx=1 / 32), FluidMaterial(density=1.0, bulk_modulus=200.0))
    sb.reserve_fluid(LARGE_ENV_PARTICLES)
    big_layout, _ = sb.build()
    assert MPMSolver(big_layout, SolverConfig()).describe()["sort_every"] == AUTO_SORT_EVERY
    for bad in (-1, 2.5, True, "10"):
        with pytest.raises(ValueError, match="sort_every"):
            SolverConfig(sort_every=bad)
