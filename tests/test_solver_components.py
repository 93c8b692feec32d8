"""The solver's helper components: the B-spline stencil, face codes, the rigid coupling choice."""

import numpy as np
import taichi as ti

from fsc_torchrl.sim import Domain, FluidMaterial, MPMSolver, SceneBuilder, SolverConfig, geometry
from fsc_torchrl.sim.config import BOUNDARY_TYPES, Face
from fsc_torchrl.sim.stencil import (interior_quadratic_stencil, quadratic_stencil, stencil_offsets,
                                     stencil_weight)


def test_face_codes_name_the_boundary_types():
    assert BOUNDARY_TYPES == ("slip", "sticky", "open")
    assert [Face.parse(name) for name in BOUNDARY_TYPES] == [Face.SLIP, Face.STICKY, Face.OPEN]


def test_stencil_weights_are_a_partition_of_unity_and_reproduce_the_position():
    xs = np.array([[0.5, 0.7], [3.2, 9.99], [5.5, 1.0], [-0.3, 0.2]], dtype=np.float32)
    out = ti.field(ti.f32, shape=(len(xs), 2, 3))  # [point, floor/truncation, (sum w, sum w x_i . e0, base0)]
    pts = ti.Vector.field(2, ti.f32, shape=len(xs))
    pts.from_numpy(xs)

    @ti.kernel
    def run():
        for i in range(len(xs)):
            xp = pts[i]
            for k in ti.static(range(2)):
                base, fx, w = ti.static(quadratic_stencil, interior_quadratic_stencil)[k](xp)
                total, first_moment = 0.0, 0.0
                for off in ti.static(stencil_offsets(2)):
                    weight = stencil_weight(w, off)
                    total += weight
                    first_moment += weight * (base[0] + off[0])
                out[i, k, 0], out[i, k, 1], out[i, k, 2] = total, first_moment, base[0]

    run()
    r = out.to_numpy()
    np.testing.assert_allclose(r[:, 0, 0], 1.0, rtol=1e-6)  # weights sum to 1
    np.testing.assert_allclose(r[:, 0, 1], xs[:, 0], atol=1e-5)  # and interpolate x linearly
    np.testing.assert_array_equal(r[:, 0, 2], np.floor(xs[:, 0] - 0.5))
    interior = np.all(xs >= 0.5, axis=1)
    np.testing.assert_array_equal(r[interior, 0], r[interior, 1])  # the same stencil where both apply


def test_two_phase_without_bodies_runs_the_shared_coupling():

    def pool(with_body):
        sb = SceneBuilder(Domain((1.0, 1.0), dx=1 / 16), FluidMaterial(density=1.0, bulk_modulus=100.0))
        sb.add_fluid_box((0.3, 0.3), (0.6, 0.5))
        if with_body:
            sb.add_body(geometry.sample_shape(geometry.Ball(0.08), (0.45, 0.7), 1 / 32, 2), density=0.5)
        return sb.build()[0]

    config = SolverConfig(dt=1e-3, substeps=2, rigid_coupling="two_phase")
    assert MPMSolver(pool(False), config).describe()["rigid_coupling"] == "shared"
    assert MPMSolver(pool(True), config).describe()["rigid_coupling"] == "two_phase"
