"""Solid shapes and their particle sampling (NumPy only).

A shape is described in its own frame, centred on the origin; :func:`sample_shape` fills it with
particles on a jittered lattice (one particle per lattice cell, displaced uniformly inside its
cell), which gives an even density without the aliasing of a regular lattice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Ball:
    """A disc (2D) or ball (3D) of ``radius`` (m)."""

    radius: float

    def half_extent(self, dim: int) -> np.ndarray:
        return np.full(dim, self.radius)

    def contains(self, q: np.ndarray) -> np.ndarray:
        return np.sum(q * q, axis=1) <= self.radius**2

    def volume(self, dim: int) -> float:
        return math.pi * self.radius**2 if dim == 2 else 4.0 / 3.0 * math.pi * self.radius**3


@dataclass(frozen=True)
class Box:
    """An axis-aligned rectangle/cuboid with ``half_extents`` (m) per axis."""

    half_extents: tuple

    def half_extent(self, dim: int) -> np.ndarray:
        h = np.asarray(self.half_extents, dtype=np.float64)
        if h.shape != (dim,):
            raise ValueError(f"Box.half_extents {self.half_extents!r} does not match dim {dim}")
        return h

    def contains(self, q: np.ndarray) -> np.ndarray:
        return np.all(np.abs(q) <= self.half_extent(q.shape[1]), axis=1)

    def volume(self, dim: int) -> float:
        return float(np.prod(2.0 * self.half_extent(dim)))


@dataclass(frozen=True)
class Cross:
    """A plus sign (2D) or three orthogonal bars (3D): bars of length ``2 * arm`` and square
    cross-section of side ``width`` (m)."""

    arm: float
    width: float

    def half_extent(self, dim: int) -> np.ndarray:
        return np.full(dim, self.arm)

    def contains(self, q: np.ndarray) -> np.ndarray:
        a = np.abs(q)
        inside = np.zeros(len(q), dtype=bool)
        for axis in range(q.shape[1]):
            others = [d for d in range(q.shape[1]) if d != axis]
            inside |= (a[:, axis] <= self.arm) & np.all(a[:, others] <= 0.5 * self.width, axis=1)
        return inside

    def volume(self, dim: int) -> float:
        # dim bars of length 2 arm overlapping in the central width^dim cube
        w = self.width
        return dim * 2.0 * self.arm * w ** (dim - 1) - (dim - 1) * w**dim


@dataclass(frozen=True)
class Octahedron:
    """``|x| + |y| (+ |z|) <= radius`` (m): a diamond in 2D, a regular octahedron in 3D."""

    radius: float

    def half_extent(self, dim: int) -> np.ndarray:
        return np.full(dim, self.radius)

    def contains(self, q: np.ndarray) -> np.ndarray:
        return np.sum(np.abs(q), axis=1) <= self.radius

    def volume(self, dim: int) -> float:
        return 2.0 * self.radius**2 if dim == 2 else 4.0 / 3.0 * self.radius**3


SHAPES = {"ball": Ball, "box": Box, "cross": Cross, "octahedron": Octahedron}


def make_shape(kind: str, **params):
    """Build a shape by name (``ball``, ``box``, ``cross``, ``octahedron``)."""
    try:
        cls = SHAPES[kind]
    except KeyError:
        raise ValueError(f"unknown shape {kind!r}; valid: {sorted(SHAPES)}") from None
    return cls(**params)


def lattice(lo, hi, counts, rng: np.random.Generator | None = None, jitter: float = 0.0) -> np.ndarray:
    """``prod(counts)`` points filling the box ``[lo, hi]`` (m), one per cell of a
    ``counts``-cell lattice: the cell centres, displaced uniformly by up to ``jitter / 2`` of a
    cell per axis when ``rng`` is given."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.int64)
    if lo.shape != hi.shape or counts.shape != lo.shape or np.any(hi <= lo) or np.any(counts < 1):
        raise ValueError(f"bad lattice box lo={lo.tolist()} hi={hi.tolist()} counts={counts.tolist()}")
    cell = (hi - lo) / counts
    axes = [lo[a] + (np.arange(counts[a]) + 0.5) * cell[a] for a in range(len(lo))]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(lo))
    if rng is not None and jitter > 0:
        pts = pts + (rng.random(pts.shape) - 0.5) * jitter * cell
    return pts


def jittered_lattice(lo, hi, spacing: float, rng: np.random.Generator | None = None, jitter: float = 1.0):
    """Points filling the box ``[lo, hi]`` at one per ``spacing``-sized cell (see :func:`lattice`).

    Parameters
    ----------
    lo, hi:
        Box corners (m).
    spacing:
        Lattice spacing (m); each point stands for a volume ``spacing ** dim``.
    rng:
        Random generator for the jitter; None gives the cell centres.
    jitter:
        Fraction of a cell by which points are displaced (0: regular lattice).
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    if lo.shape != hi.shape or np.any(hi <= lo):
        raise ValueError(f"empty box lo={lo.tolist()} hi={hi.tolist()}")
    if not spacing > 0:
        raise ValueError(f"spacing must be positive, got {spacing!r}")
    counts = np.maximum(np.floor((hi - lo) / spacing + 1e-9).astype(int), 1)
    return lattice(lo, hi, counts, rng, jitter)


def sample_shape(shape, center, spacing: float, dim: int, rng: np.random.Generator | None = None,
                 rotation: np.ndarray | None = None, jitter: float = 0.0) -> np.ndarray:
    """Particles (``[n, dim]``, m) filling ``shape`` placed at ``center`` with optional rotation.

    The default is a regular lattice (``jitter=0``), so that a rigid body's rest shape is
    symmetric and its centre of mass is its geometric centre.
    """
    h = shape.half_extent(dim)
    q = jittered_lattice(-h, h, spacing, rng, jitter)
    q = q[shape.contains(q)]
    if len(q) == 0:
        raise ValueError(f"{shape!r} holds no particle at spacing {spacing}")
    if rotation is not None:
        q = q @ np.asarray(rotation, dtype=np.float64).T
    return q + np.asarray(center, dtype=np.float64)


def rotation_2d(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def rotation_3d(axis, angle: float) -> np.ndarray:
    """Rotation by ``angle`` (rad) about ``axis`` (Rodrigues)."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx
