"""Measurements on particle copies (``MPMSolver.particles`` dicts) and on recorded series."""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from ..sim.materials import Material

FLUID, RIGID = int(Material.FLUID), int(Material.RIGID)


def kinetic_energy(p: dict, mat: int = FLUID) -> float:
    """Kinetic energy (J; J/m in 2D) of the active particles of material ``mat``."""
    sel = p["active"] & (p["mat"] == mat)
    m = p["mass"][sel].astype(np.float64)
    v = p["v"][sel].astype(np.float64)
    return float(0.5 * np.sum(m * np.sum(v * v, axis=1)))


def total_mass(p: dict) -> float:
    """Sum of the masses of all active particles (kg), accumulated in float64."""
    return float(np.sum(p["mass"][p["active"]].astype(np.float64)))


def max_speed(*envs: dict) -> float:
    """Largest particle speed (m/s) over every particle of the given envs' copies (NaN if any
    speed is: a blown-up run must not pass the speed-of-sound check)."""
    return float(np.max([np.sqrt(np.sum(p["v"] ** 2, axis=1)).max() for p in envs]))


def free_surface_height(p: dict, region_lo, region_hi, strip: float, spacing: float) -> float:
    """Free-surface height (m) of the fluid in the horizontal box ``[region_lo, region_hi]``
    (coordinates of the horizontal axes: x, or x and z): the median over strips of width
    ``strip`` of the highest fluid particle, plus half a particle spacing (the particle's own
    extent)."""
    sel = p["active"] & (p["mat"] == FLUID)
    x = p["x"][sel]
    horiz = [0] if x.shape[1] == 2 else [0, 2]
    lo, hi = np.asarray(region_lo, dtype=float), np.asarray(region_hi, dtype=float)
    inside = np.all((x[:, horiz] >= lo) & (x[:, horiz] <= hi), axis=1)
    x = x[inside]
    if len(x) == 0:
        raise ValueError("no fluid particle in the free-surface measurement region")
    cells = np.floor((x[:, horiz] - lo) / strip).astype(np.int64)
    key = cells[:, 0] if len(horiz) == 1 else cells[:, 0] * 100003 + cells[:, 1]
    order = np.argsort(key)
    key, y = key[order], x[order, 1]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    tops = np.maximum.reduceat(y, starts)
    return float(np.median(tops) + 0.5 * spacing)


def interp_series(t: Sequence[float], y: Sequence[float], at: float) -> Optional[float]:
    """``y`` interpolated at ``at``; None outside the span of ``t``."""
    t, y = np.asarray(t), np.asarray(y)
    if len(t) == 0 or at < t[0] or at > t[-1]:
        return None
    return float(np.interp(at, t, y))


def windowed_speed(t, x, window: float) -> np.ndarray:
    """Slope of least-squares lines through ``(t, x)`` over sliding windows of ``window`` s."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    dt = np.median(np.diff(t))
    w = max(2, int(round(window / dt)) + 1)
    return np.asarray([np.polyfit(t[i:i + w], x[i:i + w], 1)[0] for i in range(len(t) - w + 1)])


def snapshot(p: dict, every: int = 1) -> dict:
    """Positions and materials of every ``every``-th active particle, for the plots."""
    sel = p["active"]
    return {"x": p["x"][sel][::every].astype(np.float32), "mat": p["mat"][sel][::every]}


def env_particles(solver) -> list:
    """Every env's particles as one dict per env, from a single copy off the device."""
    every = solver.particles(None)
    return [{name: a[k] for name, a in every.items()} for k in range(solver.num_envs)]


def tilt(rotation: np.ndarray) -> float:
    """Angle (rad) between a body's up axis and the world's y axis (2D: |rotation angle|)."""
    return float(math.acos(float(np.clip(rotation[1, 1], -1.0, 1.0))))


def rotation_angle(r: np.ndarray) -> float:
    """Angle (rad) of the rotation matrix ``r``."""
    if r.shape == (2, 2):
        return abs(math.atan2(r[1, 0], r[0, 0]))
    return float(math.acos(float(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0))))
