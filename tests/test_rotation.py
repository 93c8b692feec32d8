"""Rotation extraction used by shape matching."""

import numpy as np
import pytest
import taichi as ti

from fsc_torchrl.sim.geometry import rotation_3d
from fsc_torchrl.sim.rotations import extract_rotation_3d, polar_rotation

_out = None


def _run3d(a, r0, calls=1):
    """``calls`` warm-started extractions, as over consecutive substeps."""
    global _out
    if _out is None:
        _out = ti.Matrix.field(3, 3, ti.f32, shape=())
    r = np.asarray(r0)
    for _ in range(calls):
        _rot3d(ti.Matrix(np.asarray(a).tolist()), ti.Matrix(r.tolist()), _out)
        r = _out.to_numpy()
    return r


@ti.kernel
def _rot3d(a: ti.types.matrix(3, 3, ti.f32), r0: ti.types.matrix(3, 3, ti.f32), out: ti.template()):
    out[None] = extract_rotation_3d(a, r0, 8)


@ti.kernel
def _rot2d(a: ti.types.matrix(2, 2, ti.f32)) -> ti.f32:
    r = polar_rotation(a)
    return ti.atan2(r[1, 0], r[0, 0])


@pytest.mark.parametrize("scale", [1.0, 1e-6])
def test_3d_rotation_recovered_from_stretched_matrix(scale):
    rot = rotation_3d([1.0, 2.0, 3.0], 0.7)
    a = rot @ np.diag([1.3, 0.8, 1.1]) * scale
    # warm start 0.01 rad away: more than a body turns in one substep (25 rad/s x 2e-4 s)
    got = _run3d(a / np.trace(a.T @ a) ** 0.5, rotation_3d([1.0, 2.0, 3.0], 0.69))
    np.testing.assert_allclose(got, rot, atol=2e-5)
    np.testing.assert_allclose(got @ got.T, np.eye(3), atol=1e-5)


def test_3d_rotation_converges_from_a_far_guess_over_substeps():
    rot = rotation_3d([0.0, 0.0, 1.0], 0.3)
    got = _run3d(rot, np.eye(3), calls=3)
    np.testing.assert_allclose(got, rot, atol=1e-5)
    assert np.linalg.det(got) == pytest.approx(1.0, abs=1e-5)


def test_2d_polar_angle():
    c, s = np.cos(1.1), np.sin(1.1)
    a = np.array([[c, -s], [s, c]]) @ np.diag([2.0, 0.5])
    assert _rot2d(ti.Matrix(a.tolist())) == pytest.approx(1.1, abs=1e-5)
