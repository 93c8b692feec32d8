"""What every scene spec shares: point helpers, time stepping and materials scaled by ``quality``,
and the authors' unit-square 2D world (see the package docstring)."""

from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from ..config import FluidMaterial, SolverConfig
from ..geometry import Ball, sample_shape


def box_counts(extent, n_particles: int) -> tuple:
    """Lattice counts per axis of a box of ``extent`` (m) holding about ``n_particles`` with
    nearly cubic cells."""
    extent = np.asarray(extent, dtype=np.float64)
    s = (np.prod(extent) / n_particles) ** (1.0 / len(extent))
    counts = np.maximum(np.round(extent / s).astype(int), 1)
    # fix the last axis so the product is as close to the target as possible
    rest = int(np.prod(counts[:-1]))
    counts[-1] = max(int(round(n_particles / rest)), 1)
    return tuple(int(c) for c in counts)


def body_points(shape, center, n_particles: int, dim: int) -> tuple:
    """A regular lattice filling ``shape`` (:mod:`fsc_torchrl.sim.geometry`) at ``center`` with the
    particle count closest to ``n_particles``; returns ``(points, spacing)`` with the
    volume-consistent spacing ``(shape volume / count) ** (1 / dim)``. The lattice is symmetric
    about the centre, so for the symmetric shapes the centre of mass is the geometric centre."""
    vol = shape.volume(dim)
    s0 = (vol / n_particles) ** (1.0 / dim)
    best = None
    for s in s0 * np.linspace(0.85, 1.15, 61):
        n = len(sample_shape(shape, np.zeros(dim), float(s), dim))
        if best is None or abs(n - n_particles) < abs(best[1] - n_particles):
            best = (float(s), n)
    pts = sample_shape(shape, center, best[0], dim)
    return pts, (vol / len(pts)) ** (1.0 / dim)


def ball_points(radius: float, center, n_particles: int, dim: int) -> tuple:
    """:func:`body_points` of a disc/ball of ``radius`` (m)."""
    return body_points(Ball(radius), center, n_particles, dim)


# ---------------------------------------------------------------------------------------------
# the spoon
# ---------------------------------------------------------------------------------------------



def scaled_int(base: float, factor: float, name: str) -> int:
    v = base * factor
    if abs(v - round(v)) > 1e-6 * max(1.0, abs(v)) or round(v) < 1:
        raise ValueError(f"{name} = {base} * {factor} = {v} is not a positive integer; choose another quality")
    return int(round(v))


class SceneSpec:
    """What the scene specs share: time stepping and materials scaled by ``quality``."""

    def _count(self, base: int) -> int:
        """A particle count at quality 1 scaled to this quality (``quality ** dim``)."""
        return int(round(base * self.quality**self.dim))

    @property
    def n_ball(self) -> int:
        """Particles per ball/body (every spec sets ``base_ball_particles``, its count at quality 1)."""
        return self._count(self.base_ball_particles)

    @property
    def dt(self) -> float:
        return self.base_dt / self.quality

    @property
    def substeps(self) -> int:
        return scaled_int(self.base_substeps, self.quality, "substeps")

    @property
    def fluid(self) -> FluidMaterial:
        return FluidMaterial(density=self.fluid_density, bulk_modulus=self.bulk_modulus)

    def solver_config(self, schedule: str = "auto", **overrides) -> SolverConfig:
        gravity = (0.0, -self.gravity) + (0.0,) * (self.dim - 2)
        kw = dict(dt=self.dt, substeps=self.substeps, gravity=gravity, max_grid_speed=self.max_grid_speed,
                  schedule=schedule)
        kw.update(overrides)
        return SolverConfig(**kw)

    def with_quality(self, quality: float):
        return replace(self, quality=quality)

    def make(self, rng: Optional[np.random.Generator] = None, schedule: str = "auto") -> tuple:
        """``(layout, state, solver_config)``."""
        layout, state = self.build(rng)
        return layout, state, self.solver_config(schedule)


@dataclass(frozen=True)
class UnitSquareWorld(SceneSpec):
    """The authors' 2D world, shared by the scoop and squeeze scenes: a unit square of fluid
    under gravity, stepped at 8 ms per control step at every quality."""

    quality: float = 2.0  #: resolution factor (see the module docstring)
    size: float = 1.0  #: side of the square domain (m)
    base_res: int = 64  #: grid nodes per axis at quality 1
    fluid_density: float = 3.2  #: kg/m^2
    bulk_modulus: float = 1400.0  #: Pa m; speed of sound sqrt(1400 / 3.2) = 20.9 m/s
    gravity: float = 60.0  #: m/s^2, downward
    base_dt: float = 4.0e-4  #: substep at quality 1 (s); acoustic CFL 0.53
    base_substeps: int = 20  #: substeps per control step at quality 1 (control step 8 ms)
    max_grid_speed: Optional[float] = 10.0  #: grid velocity clamp (m/s), as in the reference code

    dim = 2

    @property
    def res(self) -> int:
        return scaled_int(self.base_res, self.quality, "grid resolution")

    @property
    def dx(self) -> float:
        return self.size / self.res

    # each 2D scene sets base_fluid_particles (a count at quality 1)
    @property
    def n_fluid(self) -> int:
        return self._count(self.base_fluid_particles)

