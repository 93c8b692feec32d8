"""Shape sampling: particle counts match the shapes' areas and volumes."""

import math

import numpy as np
import pytest

from fsc_torchrl.sim import geometry

SPACING = 0.01


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize(
    "shape, measure",
    [
        (geometry.Ball(0.1), {2: math.pi * 0.1**2, 3: 4 / 3 * math.pi * 0.1**3}),
        (geometry.Cross(arm=0.1, width=0.04), {2: 2 * 0.2 * 0.04 - 0.04**2,
                                              3: 3 * 0.2 * 0.04**2 - 2 * 0.04**3}),
        (geometry.Octahedron(0.1), {2: 2 * 0.1**2, 3: 4 / 3 * 0.1**3}),
    ],
)
def test_sampled_volume_matches_shape(shape, measure, dim):
    pts = geometry.sample_shape(shape, np.zeros(dim), SPACING, dim)
    assert len(pts) * SPACING**dim == pytest.approx(measure[dim], rel=0.08)
    np.testing.assert_allclose(pts.mean(0), 0.0, atol=SPACING / 2)  # symmetric rest shape


def test_box_and_rotation_and_placement():
    box = geometry.Box((0.1, 0.05))
    pts = geometry.sample_shape(box, (0.5, 0.5), SPACING, 2, rotation=geometry.rotation_2d(math.pi / 2))
    assert len(pts) == 20 * 10
    extent = pts.max(0) - pts.min(0)
    np.testing.assert_allclose(extent, [0.09, 0.19], atol=1e-9)  # rotated by 90 degrees
    np.testing.assert_allclose(pts.mean(0), [0.5, 0.5], atol=1e-9)
    with pytest.raises(ValueError, match="does not match dim"):
        geometry.sample_shape(box, (0, 0, 0), SPACING, 3)


def test_jittered_lattice_is_stratified_and_seeded():
    a = geometry.jittered_lattice((0, 0), (1, 0.5), 0.1, np.random.default_rng(1))
    b = geometry.jittered_lattice((0, 0), (1, 0.5), 0.1, np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    assert a.shape == (50, 2)
    cells = np.floor(a / 0.1).astype(int)
    assert len({tuple(c) for c in cells}) == 50  # exactly one point per cell


def test_rotation_3d_is_a_rotation():
    r = geometry.rotation_3d((1, 1, 0), 0.4)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
