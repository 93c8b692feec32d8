"""The same solver in 3D: spout emission, rigid bodies in the jet, sampling and rendering."""

import math

import numpy as np
import pytest

from fsc_torchrl.sim import Collider, Domain, FluidMaterial, Material, MPMSolver, SceneBuilder, SolverConfig, geometry

DOMAIN = Domain((0.48, 0.32, 0.32), dx=0.02)
FLUID = FluidMaterial(density=1.0, bulk_modulus=100.0)
CONFIG = SolverConfig(dt=5e-4, substeps=8, gravity=(0.0, -9.8, 0.0))
SPOUT_SPEED, SPOUT_RADIUS = 2.0, 0.03


def scene(seed, cube_x=0.24):
    rng = np.random.default_rng(seed)
    sb = SceneBuilder(DOMAIN, FLUID, rng=rng)
    sb.add_body(geometry.sample_shape(geometry.Box((0.03, 0.03, 0.03)), (cube_x, 0.2, 0.16), 0.01, 3), density=0.4)
    sb.add_spout((0.24, 0.07, 0.16), (0.0, 1.0, 0.0), speed=SPOUT_SPEED, radius=SPOUT_RADIUS)
    sb.add_collider(Collider((0.0, 0.0, 0.0), (0.48, 0.1, 0.32), materials=("rigid",)))  # a floor for the cube
    sb.reserve_fluid(3000)
    sb.set_fluid_region((0.06, 0.06, 0.06), (0.42, 0.26, 0.26))
    return sb.build()


@pytest.fixture(scope="module")
def solver():
    layout, _ = scene(0)
    return MPMSolver(layout, CONFIG, num_envs=2)


def test_spout_jet_lifts_a_light_cube_which_stays_rigid(solver):
    layout, s0 = scene(0)
    _, s1 = scene(1, cube_x=0.36)  # env 1: the cube is beside the jet
    solver.reset([s0, s1])
    n = layout.bodies[0].n_particles
    d0 = np.linalg.norm(s0.x[:n, None] - s0.x[None, :n], axis=-1)
    for _ in range(25):  # 0.1 s
        solver.step()
    assert not solver.unstable.any()
    emitted = solver.spout_state()["emitted"][:, 0]
    vol = (DOMAIN.dx / 2) ** 3
    expected = math.pi * SPOUT_RADIUS**2 * SPOUT_SPEED * 0.1 / vol
    np.testing.assert_allclose(emitted, expected, rtol=0.05)
    x = solver.particles(0)["x"][:n]
    d1 = np.linalg.norm(x[:, None] - x[None], axis=-1)
    assert np.abs(d1 - d0).max() < 1e-3 * d0.max()
    body = solver.body_state()
    assert body["position"][0, 0, 1] > 0.2 + 0.01  # pushed up by the jet
    assert body["position"][1, 0, 1] < 0.2  # the other one fell
    np.testing.assert_allclose(body["rotation"][0, 0] @ body["rotation"][0, 0].T, np.eye(3), atol=1e-4)


def test_velocity_field_and_frames_have_xyz_layout(solver):
    solver.reset([scene(0)[1], scene(1)[1]])
    for _ in range(10):
        solver.step()
    field = solver.velocity_field()
    assert field.shape == (2, 3, 24, 16, 16)
    vy = field[0, 1]
    # the jet rises along y above the spout at (x, z) = (0.24, 0.16) -> node index (11 or 12, ., 7 or 8)
    assert vy[11:13, 5:9, 7:9].mean() > 0.5
    assert np.abs(vy[:4]).max() < 1e-6  # nothing near x = 0
    p = solver.particles(0)
    fluid = p["active"] & (p["mat"] == int(Material.FLUID))
    assert fluid.sum() > 0
    frames = solver.render(48)
    assert frames.shape == (2, 32, 48, 3) and frames.dtype == np.uint8
    assert (frames[0] != frames[0, 0, 0]).any()
