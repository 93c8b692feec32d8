"""Solver invariants: batching, partial resets, determinism, rigid projection, drivers, walls,
colliders, spouts, instability handling, sampling and rendering."""

import numpy as np
import pytest

from fsc_torchrl.sim import (Collider, Domain, DriverParams, ElasticMaterial, FluidMaterial, Material, MPMSolver,
                             SceneBuilder, SolverConfig, WallParams, geometry)

DOMAIN = Domain((1.0, 1.0), dx=1 / 32)
FLUID = FluidMaterial(density=1.0, bulk_modulus=200.0)
CONFIG = SolverConfig(dt=5e-4, substeps=10, gravity=(0.0, -20.0))
CAPACITY = 2000


def mixed_scene(seed, spoon_x=0.3):
    """Fluid, a rigid ball, a spoon-like driver and a moving wall on a 32^2 grid."""
    rng = np.random.default_rng(seed)
    sb = SceneBuilder(DOMAIN, FLUID, rng=rng)
    sb.add_fluid_box((0.15, 0.1), (0.9, 0.4), velocity=(rng.uniform(-1, 1), 0.0))
    sb.add_body(geometry.sample_shape(geometry.Ball(0.06), (0.5, 0.55), 1 / 64, 2), density=0.5)
    sb.add_driver(geometry.jittered_lattice((-0.05, -0.01), (0.05, 0.01), 1 / 64), (spoon_x + 0.1 * rng.random(), 0.8),
                  DriverParams(max_speed=2.0, max_angular_speed=4.0))
    sb.add_wall(WallParams(axis=0, side="lower", limits=(0.1, 0.3), max_speed=1.0), position=0.1)
    return sb.build(capacity=CAPACITY)


@pytest.fixture(scope="module")
def batch3():
    layout, _ = mixed_scene(0)
    return MPMSolver(layout, CONFIG, num_envs=3)


def run(solver, steps, accel=None):
    for _ in range(steps):
        if accel is not None:
            solver.set_driver_commands(*accel)
        solver.step()


def spoon_commands(n):
    return np.tile([[[0.0, -4.0]]], (n, 1, 1)), np.full((n, 1, 1), 2.0)


def test_env_in_batch_follows_its_single_env_trajectory(batch3):
    states = [mixed_scene(s)[1] for s in (1, 2, 3)]
    batch3.reset(states)
    run(batch3, 6, spoon_commands(3))
    single = MPMSolver(states[1].layout, CONFIG, num_envs=1)
    single.reset([states[1]])
    run(single, 6, spoon_commands(1))
    a, b = batch3.particles(1), single.particles(0)
    np.testing.assert_allclose(a["x"], b["x"], atol=1e-6)
    np.testing.assert_allclose(a["v"], b["v"], atol=1e-5)
    np.testing.assert_allclose(batch3.body_state()["position"][1], single.body_state()["position"][0], atol=1e-6)
    # and the envs of the batch really differ from each other
    assert np.abs(batch3.particles(0)["x"] - a["x"]).max() > 1e-3


def test_partial_reset_leaves_other_envs_untouched(batch3):
    states = [mixed_scene(s)[1] for s in (4, 5, 6)]
    batch3.reset(states)
    run(batch3, 8)
    reference = [batch3.particles(e)["x"].copy() for e in range(3)]

    batch3.reset(states)
    run(batch3, 4)
    before = [batch3.particles(e)["x"].copy() for e in (0, 2)]
    batch3.reset([mixed_scene(9)[1]], env_ids=[1])
    after = [batch3.particles(e)["x"] for e in (0, 2)]
    for x0, x1 in zip(before, after):
        np.testing.assert_array_equal(x0, x1)
    np.testing.assert_allclose(batch3.particles(1)["x"], mixed_scene(9)[1].x, atol=1e-6)
    assert list(batch3.steps) == [4, 0, 4]
    run(batch3, 4)
    np.testing.assert_array_equal(batch3.particles(0)["x"], reference[0])
    np.testing.assert_array_equal(batch3.particles(2)["x"], reference[2])


def test_same_seed_same_result_different_seed_differs(batch3):
    finals = []
    for seeds in ((7, 7, 8), (7, 7, 8)):
        batch3.reset([mixed_scene(s)[1] for s in seeds])
        run(batch3, 5, spoon_commands(3))
        finals.append([batch3.particles(e)["x"].copy() for e in range(3)])
    np.testing.assert_array_equal(finals[0][0], finals[1][0])
    np.testing.assert_array_equal(finals[0][0], finals[0][1])  # same seed in two slots
    assert np.abs(finals[0][0] - finals[0][2]).max() > 1e-3


@pytest.mark.parametrize("coupling", ["shared", "two_phase"])
def test_particle_parallel_schedule_agrees_with_env_parallel(coupling):
    layout, state = mixed_scene(11)
    results = []
    for schedule in ("env_parallel", "particle_parallel"):
        config = SolverConfig(dt=5e-4, substeps=10, gravity=(0.0, -20.0), schedule=schedule, rigid_coupling=coupling)
        s = MPMSolver(layout, config, num_envs=2)
        assert s.describe()["rigid_coupling"] == coupling
        s.reset([state, mixed_scene(12)[1]])
        run(s, 4, spoon_commands(2))
        results.append((s.particles(0)["x"], s.body_state()["position"], s.driver_state()["center"]))
    np.testing.assert_allclose(results[0][0], results[1][0], atol=1e-4)
    np.testing.assert_allclose(results[0][1], results[1][1], atol=1e-4)
    np.testing.assert_allclose(results[0][2], results[1][2], atol=1e-6)


def flying_blob(x0, velocity):
    """A small block of fluid and a light ball thrown across the 32^2 grid, far from the walls."""
    sb = SceneBuilder(DOMAIN, FLUID, rng=np.random.default_rng(3))
    sb.add_fluid_box((x0, 0.45), (x0 + 0.1, 0.55), velocity=velocity)
    sb.add_body(geometry.sample_shape(geometry.Ball(0.04), (x0 + 0.05, 0.65), 1 / 64, 2), density=0.5,
                velocity=velocity)
    return sb.build(capacity=600)


@pytest.mark.parametrize("coupling", ["shared", "two_phase"])
def test_env_parallel_grid_box_is_exact(coupling):
    """env_parallel clears and updates only the box of nodes the last P2G touched: a blob flying
    across the grid (and an env reset to a blob elsewhere) moves as under the full-grid
    schedule, the box is smaller than the grid, holds every particle's stencil, and every node
    outside it is zero."""
    layout, left = flying_blob(0.2, (3.0, 1.0))
    _, right = flying_blob(0.65, (-3.0, 1.0))
    results = []
    for schedule in ("env_parallel", "particle_parallel"):
        config = SolverConfig(dt=5e-4, substeps=10, gravity=(0.0, -20.0), schedule=schedule, rigid_coupling=coupling)
        s = MPMSolver(layout, config, num_envs=2)
        s.reset([left, left])
        run(s, 5)
        s.reset([right], env_ids=[1])  # the box jumps to the other side
        run(s, 5)
        results.append(s)
    box, full = results
    np.testing.assert_allclose(box.particles(None)["x"], full.particles(None)["x"], atol=1e-4)
    np.testing.assert_allclose(box.body_state()["position"], full.body_state()["position"], atol=1e-4)
    lo, end = box.box_lo.to_numpy(), box.box_end.to_numpy()
    gm, gv = box.gm.to_numpy(), box.gv.to_numpy()
    for b in range(2):
        assert np.prod(end[b] - lo[b]) < 0.25 * np.prod(layout.domain.res)
        p = box.particles(b)
        base = (p["x"][p["active"].astype(bool)] / layout.domain.dx - 0.5).astype(int)
        assert (base >= lo[b]).all() and (base + 3 <= end[b]).all()
        outside = np.ones(layout.domain.res, dtype=bool)
        outside[lo[b][0]:end[b][0], lo[b][1]:end[b][1]] = False
        assert not gm[b][outside].any() and not gv[b][outside].any()
    assert lo[1][0] > lo[0][0] + 5  # env 1 was reset to the blob on the right


# --- rigid bodies --------------------------------------------------------------------------

def _momenta(x, v, m, dim):
    p = (m[:, None] * v).sum(0)
    c = (m[:, None] * x).sum(0) / m.sum()
    r = x - c
    if dim == 2:
        ang = (m * (r[:, 0] * v[:, 1] - r[:, 1] * v[:, 0])).sum()
    else:
        ang = (m[:, None] * np.cross(r, v)).sum(0)
    return p, np.atleast_1d(ang)


@pytest.mark.parametrize("dim", [2, 3])
def test_shape_matching_projects_velocities_preserving_momentum(dim):
    dom = Domain((0.5,) * dim, dx=1 / 32)
    rng = np.random.default_rng(0)
    sb = SceneBuilder(dom, FLUID, rng=rng)
    shape = geometry.Box((0.06, 0.03) if dim == 2 else (0.06, 0.03, 0.04))
    pts = geometry.sample_shape(shape, (0.25,) * dim, 1 / 64, dim)
    sb.add_body(pts, density=2.0, velocity=rng.normal(size=(len(pts), dim)))  # non-rigid velocities
    layout, state = sb.build()
    s = MPMSolver(layout, SolverConfig(dt=2e-4, substeps=1, gravity=(0.0,) * dim), num_envs=1)
    s.reset([state])
    after = s.particles(0)
    p0, l0 = _momenta(state.x.astype(np.float64), state.v.astype(np.float64), state.mass.astype(np.float64), dim)
    p1, l1 = _momenta(after["x"].astype(np.float64), after["v"].astype(np.float64), after["mass"].astype(np.float64), dim)
    np.testing.assert_allclose(p1, p0, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(l1, l0, rtol=1e-3, atol=1e-7)
    # the velocity field is now rigid: v = V + omega x r
    body = s.body_state()
    c, vel, w = body["position"][0, 0], body["velocity"][0, 0], body["angular_velocity"][0, 0]
    r = after["x"] - c
    rigid_v = vel + (np.stack([-w[0] * r[:, 1], w[0] * r[:, 0]], 1) if dim == 2 else np.cross(w, r))
    np.testing.assert_allclose(after["v"], rigid_v, atol=1e-4)


def test_free_rigid_body_keeps_shape_momentum_and_spin():
    dom = Domain((1.0, 1.0), dx=1 / 32)
    sb = SceneBuilder(dom, FLUID)
    pts = geometry.sample_shape(geometry.Box((0.08, 0.03)), (0.4, 0.5), 1 / 64, 2)
    sb.add_body(pts, density=2.0, velocity=(0.5, 0.2), angular_velocity=3.0)
    layout, state = sb.build()
    s = MPMSolver(layout, SolverConfig(dt=5e-4, substeps=20, gravity=(0.0, 0.0)), num_envs=1)
    s.reset([state])
    d0 = np.linalg.norm(state.x[:, None] - state.x[None], axis=-1)
    for _ in range(10):  # 0.1 s
        s.step()
    x = s.particles(0)["x"]
    d1 = np.linalg.norm(x[:, None] - x[None], axis=-1)
    assert np.abs(d1 - d0).max() < 1e-3 * d0.max()
    body = s.body_state()
    np.testing.assert_allclose(body["velocity"][0, 0], [0.5, 0.2], atol=2e-3)
    np.testing.assert_allclose(body["angular_velocity"][0, 0], [3.0], rtol=2e-2)
    np.testing.assert_allclose(body["position"][0, 0], np.array([0.4, 0.5]) + 0.1 * np.array([0.5, 0.2]), atol=2e-3)
    assert body["angle"][0, 0] == pytest.approx(0.3, abs=0.01)


@pytest.mark.parametrize("coupling", ["shared", "two_phase"])
def test_fluid_and_body_exchange_momentum_without_losing_any(coupling):
    # no gravity, no walls reached: a ball shot into a fluid blob slows down and pushes the
    # fluid; the total momentum of both is conserved (two_phase: the stress force split by
    # volume between the phases sums to the same force)
    sb = SceneBuilder(DOMAIN, FLUID, rng=np.random.default_rng(0))
    sb.add_fluid_box((0.45, 0.3), (0.75, 0.7))
    sb.add_body(geometry.sample_shape(geometry.Ball(0.05), (0.38, 0.5), 1 / 64, 2), density=0.5, velocity=(2.0, 0.3))
    layout, state = sb.build()
    s = MPMSolver(layout, SolverConfig(dt=5e-4, substeps=10, gravity=(0.0, 0.0), rigid_coupling=coupling), num_envs=1)
    s.reset([state])
    p0 = (state.mass[:, None] * state.v).astype(np.float64).sum(0)
    for _ in range(6):  # 0.03 s: the ball enters the blob
        s.step()
    after = s.particles(0)
    p1 = (after["mass"][:, None].astype(np.float64) * after["v"]).sum(0)
    np.testing.assert_allclose(p1, p0, rtol=1e-3, atol=1e-5)
    nb = layout.n_body_particles
    body_p = (after["mass"][:nb, None] * after["v"][:nb]).sum(0)
    assert body_p[0] < 0.9 * p0[0], "the fluid must brake the ball"
    assert not s.unstable.any()


def test_unknown_rigid_coupling_is_rejected():
    with pytest.raises(ValueError, match="unknown rigid_coupling 'mixed'.*two_phase"):
        SolverConfig(rigid_coupling="mixed")


# --- drivers, walls, colliders, spouts -----------------------------------------------------

def test_driver_moves_rigidly_with_clamped_speed_and_stays_in_bounds(batch3):
    batch3.reset([mixed_scene(s)[1] for s in (1, 1, 1)])
    rest = batch3.particles(0)["x"][batch3.layout.driver_offsets[0]: batch3.layout.free_start].copy()
    # push env 0 down hard, env 1 right, env 2 spin only
    lin = np.array([[[0.0, -50.0]], [[50.0, 0.0]], [[0.0, 0.0]]])
    ang = np.array([[[0.0]], [[0.0]], [[40.0]]])
    batch3.set_driver_commands(lin, ang)
    run(batch3, 40)  # 0.2 s
    st = batch3.driver_state()
    assert np.all(np.abs(st["velocity"]) <= 2.0 + 1e-5)
    assert np.all(np.abs(st["angular_velocity"]) <= 4.0 + 1e-5)
    x = batch3.particles(1)["x"][batch3.layout.driver_offsets[0]: batch3.layout.free_start]
    lo, hi = DOMAIN.interior_lo, DOMAIN.interior_hi
    for e in range(3):
        xe = batch3.particles(e)["x"][batch3.layout.driver_offsets[0]: batch3.layout.free_start]
        assert xe.min() >= lo[0] - 1e-3 and xe.max() <= hi[0] + 1e-3
    # rigid: pairwise distances unchanged
    d0 = np.linalg.norm(rest[:, None] - rest[None], axis=-1)
    d1 = np.linalg.norm(x[:, None] - x[None], axis=-1)
    assert np.abs(d1 - d0).max() < 1e-4
    assert st["center"][1, 0, 0] > 0.6  # moved right at <= 2 m/s for 0.2 s
    assert st["angle"][2, 0] > 0.3


def test_moving_wall_pushes_fluid_and_stops_at_its_limit(batch3):
    batch3.reset([mixed_scene(s)[1] for s in (1, 2, 3)])
    batch3.set_wall_commands(np.array([[20.0], [0.0], [-20.0]]))
    run(batch3, 60)
    walls = batch3.wall_state()
    assert walls["position"][0, 0] == pytest.approx(0.3)
    assert walls["velocity"][0, 0] == 0.0
    assert walls["position"][2, 0] == pytest.approx(0.1)
    p = batch3.particles(0)
    moving = p["active"] & (p["mat"] != int(Material.DRIVER))
    assert p["x"][moving, 0].min() >= 0.3 - DOMAIN.dx  # held within a cell of the wall plane


def test_collider_stops_rigid_body_but_lets_fluid_through():
    dom = Domain((1.0, 1.0), dx=1 / 32)
    sb = SceneBuilder(dom, FLUID, rng=np.random.default_rng(0))
    shelf = Collider((0.3, 0.45), (0.7, 0.5), materials=("rigid",))
    sb.add_collider(shelf)
    sb.add_body(geometry.sample_shape(geometry.Ball(0.05), (0.5, 0.7), 1 / 64, 2), density=2.0)
    sb.add_fluid_box((0.4, 0.55), (0.6, 0.65))
    layout, state = sb.build()
    s = MPMSolver(layout, CONFIG, num_envs=1)
    s.reset([state])
    for _ in range(60):
        s.step()
    p = s.particles(0)
    body = slice(0, layout.bodies[0].n_particles)
    assert p["x"][body, 1].min() >= 0.5 - 1e-4  # resting on the shelf
    fluid = p["active"] & (p["mat"] == int(Material.FLUID))
    assert (p["x"][fluid, 1] < 0.45).mean() > 0.8  # the fluid fell through it


def test_rigid_body_thrown_at_a_wall_stays_inside_the_domain():
    # a spinning box flung into the lower-left corner: its particles are held one cell beyond
    # the wall planes like every other particle (shape matching moves the body as a whole)
    dom = Domain((1.0, 1.0), dx=1 / 32)
    sb = SceneBuilder(dom, FLUID, rng=np.random.default_rng(0))
    sb.add_body(geometry.sample_shape(geometry.Box((0.06, 0.03)), (0.2, 0.2), 1 / 64, 2), density=2.0,
                velocity=(-8.0, -8.0), angular_velocity=20.0)
    layout, state = sb.build()
    s = MPMSolver(layout, CONFIG, num_envs=1)
    s.reset([state])
    lowest = []
    for _ in range(20):
        s.step()
        lowest.append(s.particles(0)["x"][: layout.bodies[0].n_particles].min(axis=0))
    assert (np.array(lowest) >= np.array(dom.hold_lo) - 1e-5).all(), (np.min(lowest, axis=0), dom.hold_lo)
    assert not s.unstable.any()


def test_spout_emits_recycles_and_never_blocks_on_a_full_pool():
    dom = Domain((1.0, 1.0), dx=1 / 32)
    sb = SceneBuilder(dom, FLUID)
    sb.add_spout((0.5, 0.2), (0.0, 1.0), speed=2.0, radius=0.05)
    sb.reserve_fluid(400)
    sb.set_fluid_region((0.1, 0.1), (0.9, 0.6))
    layout, state = sb.build()
    s = MPMSolver(layout, SolverConfig(dt=5e-4, substeps=10, gravity=(0.0, 0.0)), num_envs=2)
    s.reset([state, state])
    assert s.particles(0)["active"].sum() == 0
    n, d = np.full((2, 1), 2.0), np.array([[[0.0, 1.0]], [[0.0, 1.0]]])
    # env 1 gets a wide spout: far more than its pool per step
    s.set_spout_commands(np.array([[[0.5, 0.2]], [[0.5, 0.2]]]), d, n, np.array([[0.05], [0.3]]))
    for _ in range(80):  # 0.4 s
        s.step()
    emitted = s.spout_state()["emitted"][:, 0]
    active = [s.particles(e)["active"].sum() for e in range(2)]
    # env 0: segment 0.1 m x 2 m/s x 0.4 s / spacing^2 = 328 particles, within its pool of 400;
    # the fluid that has left the region at y = 0.6 went back to the pool
    expected = 0.1 * 2.0 * 0.4 / (dom.dx / 2) ** 2
    assert emitted[0] == pytest.approx(expected, rel=0.05)
    assert active[0] < emitted[0]
    # env 1 asks for 6x more: the empty pool throttles it (recycling what leaves) instead of blocking
    assert active[1] <= 400 and emitted[1] > 400
    x = s.particles(0)["x"][s.particles(0)["active"]]
    assert x[:, 1].max() <= 0.6 + 1e-6


def test_elastic_block_falls_and_stays_finite():
    dom = Domain((1.0, 1.0), dx=1 / 32)
    sb = SceneBuilder(dom, FLUID, elastic=ElasticMaterial(density=1.0, youngs_modulus=400.0, poisson_ratio=0.2))
    k = sb.add_elastic(geometry.jittered_lattice((0.4, 0.5), (0.6, 0.6), 1 / 64), as_body=True)
    layout, state = sb.build()
    s = MPMSolver(layout, CONFIG, num_envs=1)
    s.reset([state])
    heights = []
    for _ in range(80):
        s.step()
        heights.append(s.body_state()["position"][0, k, 1])
    assert not s.unstable[0]
    lowest = int(np.argmin(heights))
    assert heights[lowest] < 0.2  # fell to the floor ...
    assert max(heights[lowest:]) > heights[lowest] + 0.01  # ... and bounced: it is elastic
    p = s.particles(0)
    extent = p["x"].max(0) - p["x"].min(0)
    assert 0.15 < extent[0] < 0.3 and extent[1] < 0.15  # still a block, not a puddle


# --- robustness ------------------------------------------------------------------------------

def test_exploding_env_is_flagged_frozen_and_recovers_on_reset(batch3):
    good = mixed_scene(1)[1]
    bad = mixed_scene(1)[1]
    bad.v = bad.v.copy()
    bad.v[np.flatnonzero(bad.active)[-1]] = [1e4, 0.0]  # a blow-up, far beyond instability_speed
    batch3.reset([good, bad, good])
    batch3.step()
    assert batch3.unstable.tolist() == [False, True, False]
    frozen = batch3.particles(1)["x"].copy()
    batch3.step()
    np.testing.assert_array_equal(batch3.particles(1)["x"], frozen)
    assert np.all(np.isfinite(batch3.particles(0)["x"]))
    batch3.reset([good], env_ids=[1])
    assert not batch3.unstable.any()


def test_bad_inputs_raise_clear_errors(batch3):
    with pytest.raises(ValueError, match="shape"):
        batch3.set_driver_commands(np.zeros((2, 1, 2)), np.zeros((3, 1, 1)))
    with pytest.raises(ValueError, match="non-finite"):
        batch3.set_wall_commands(np.array([[np.nan], [0.0], [0.0]]))
    with pytest.raises(ValueError, match="different layout"):
        batch3.reset([mixed_scene(0)[1], mixed_scene(0)[1], _other_layout_state()])
    with pytest.raises(ValueError, match="env_ids"):
        batch3.reset([mixed_scene(0)[1]], env_ids=[5])
    with pytest.raises(ValueError, match="too large"):
        MPMSolver(mixed_scene(0)[0], SolverConfig(dt=0.01, substeps=1))
    with pytest.raises(ValueError, match="boundary type"):
        Domain((1.0, 1.0), dx=0.1, boundary="wobbly")
    with pytest.raises(ValueError, match="multiple of dx"):
        Domain((1.0, 0.55), dx=0.1)
    with pytest.raises(ValueError, match="unknown shape"):
        geometry.make_shape("torus", radius=1.0)
    with pytest.raises(ValueError, match="outside the domain"):
        SceneBuilder(DOMAIN, FLUID).add_fluid(np.array([[0.5, 2.0]]))


def _other_layout_state():
    sb = SceneBuilder(DOMAIN, FLUID)
    sb.add_fluid_box((0.2, 0.2), (0.3, 0.3))
    return sb.build(capacity=CAPACITY)[1]


# --- observation and rendering -----------------------------------------------------------------

def test_velocity_field_is_channels_first_in_xy_order():
    dom = Domain((1.0, 0.5), dx=1 / 32)  # 32 x 16 grid: axes cannot be confused
    sb = SceneBuilder(dom, FLUID)
    sb.add_fluid_box((0.1, 0.1), (0.4, 0.3), velocity=(1.0, 0.0))  # left part only, moving +x
    layout, state = sb.build()
    s = MPMSolver(layout, SolverConfig(dt=5e-4, substeps=1, gravity=(0.0, 0.0)), num_envs=1, sample_res=(20, 10))
    s.reset([state])
    field = s.velocity_field()
    assert field.shape == (1, 2, 20, 10)
    vx, vy = field[0]
    assert np.abs(vy).max() < 1e-4
    assert vx[3, 4] == pytest.approx(1.0, abs=1e-3)  # inside the fluid: x=0.175, y=0.225
    assert np.all(vx[12:, :] == 0.0)  # x > 0.6: no fluid
    assert np.all(vx[:, 8:] == 0.0)  # y > 0.4: no fluid
    out = np.zeros((1, 2, 20, 10), dtype=np.float32)
    assert s.velocity_field(out) is out
    np.testing.assert_array_equal(out, field)
    with pytest.raises(ValueError, match="shape"):
        s.velocity_field(np.zeros((1, 2, 10, 20), dtype=np.float32))


def test_render_draws_fluid_bodies_driver_and_wall(batch3):
    batch3.reset([mixed_scene(s)[1] for s in (1, 2, 3)])
    frames = batch3.render(64)
    assert frames.shape == (3, 64, 64, 3) and frames.dtype == np.uint8
    colors = {tuple(c) for c in frames[0].reshape(-1, 3)}
    from fsc_torchrl.sim.render import BODY_PALETTE, DRIVER_COLOR, FLUID_COLOR, WALL_COLOR
    for c in (FLUID_COLOR, BODY_PALETTE[0], DRIVER_COLOR, WALL_COLOR):
        assert c in colors
