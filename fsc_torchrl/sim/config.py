"""Physical and numerical parameters of a simulation, with units.

Units are SI throughout (m, s, kg, Pa). In 2D a "density" is a mass per unit area (kg/m^2) and a
"pressure" or modulus a force per unit length (N/m = Pa*m), i.e. the 3D quantities per metre of
depth. Task scenes may use the authors' non-dimensional unit-square world (gravity 60, bulk
modulus 1400, ...): the same code runs either way, the docstrings say "m" for one length unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Optional, Sequence


class Face(IntEnum):
    """Condition on a domain face (see :class:`Domain`); the solver compiles it in as an int."""

    SLIP = 0  #: no penetration, free tangential motion
    STICKY = 1  #: no motion
    OPEN = 2  #: no wall: fluid that crosses the face is removed, solids are held inside

    @classmethod
    def parse(cls, name) -> "Face":
        return name if isinstance(name, cls) else cls[str(name).upper()]


BOUNDARY_TYPES = tuple(face.name.lower() for face in Face)
SCHEDULES = ("auto", "env_parallel", "private_grids", "particle_parallel")
RIGID_COUPLINGS = ("shared", "two_phase")


def _check_positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite positive number, got {value!r}")


@dataclass(frozen=True)
class Domain:
    """A rectangular simulation domain ``[0, size_0] x ... x [0, size_{d-1}]`` on a uniform grid.

    Parameters
    ----------
    size:
        Extent per axis (m), in x, y(, z) order; y is up. Each must be a multiple of ``dx``.
    dx:
        Grid spacing (m).
    boundary:
        Condition on each face in the order x_lo, x_hi, y_lo, y_hi(, z_lo, z_hi):
        ``"slip"`` (no penetration, free tangential motion), ``"sticky"`` (no motion) or
        ``"open"`` (no wall: fluid that crosses the face is removed, solids are held inside).
        A single string applies to every face.
    boundary_cells:
        Thickness of the boundary layer in cells (at least 3). The walls' inner faces lie at
        ``boundary_cells * dx`` from the domain faces: grid nodes on or beyond them get the
        face's condition, and particles are held at most one cell beyond them (a safety net
        that keeps every interpolation stencil inside the grid; the grid condition is what
        stops the material, so particles do not pile up on the plane).
    """

    size: tuple
    dx: float
    boundary: object = "slip"
    boundary_cells: int = 3

    def __post_init__(self):
        size = tuple(float(s) for s in self.size)
        if len(size) not in (2, 3):
            raise ValueError(f"Domain.size must have 2 or 3 entries, got {self.size!r}")
        object.__setattr__(self, "size", size)
        _check_positive("Domain.dx", self.dx)
        for axis, s in enumerate(size):
            _check_positive(f"Domain.size[{axis}]", s)
            cells = s / self.dx
            if abs(cells - round(cells)) > 1e-6 * max(1.0, cells):
                raise ValueError(
                    f"Domain.size[{axis}] = {s} is not a multiple of dx = {self.dx} ({cells:.4f} cells)"
                )
        faces = self.boundary
        if isinstance(faces, str):
            faces = (faces,) * (2 * len(size))
        faces = tuple(faces)
        if len(faces) != 2 * len(size):
            raise ValueError(f"Domain.boundary needs {2 * len(size)} entries, got {self.boundary!r}")
        for face in faces:
            if face not in BOUNDARY_TYPES:
                raise ValueError(f"unknown boundary type {face!r}; valid: {BOUNDARY_TYPES}")
        object.__setattr__(self, "boundary", faces)
        if int(self.boundary_cells) != self.boundary_cells or self.boundary_cells < 3:
            raise ValueError(f"Domain.boundary_cells must be an integer >= 3, got {self.boundary_cells!r}")
        if min(self.res) <= 2 * self.boundary_cells + 1:
            raise ValueError(f"grid {self.res} is too small for {self.boundary_cells} boundary cells")

    @property
    def dim(self) -> int:
        return len(self.size)

    @property
    def res(self) -> tuple:
        """Grid nodes per axis."""
        return tuple(int(round(s / self.dx)) for s in self.size)

    @property
    def interior_lo(self) -> tuple:
        """The walls' inner faces on each axis (m): where material is stopped."""
        return tuple(self.boundary_cells * self.dx for _ in self.size)

    @property
    def interior_hi(self) -> tuple:
        """The upper walls' inner faces (m)."""
        return tuple((r - self.boundary_cells) * self.dx for r in self.res)

    @property
    def hold_lo(self) -> tuple:
        """Particles are never let below this (m): one cell beyond the wall plane."""
        return tuple((self.boundary_cells - 1) * self.dx for _ in self.size)

    @property
    def hold_hi(self) -> tuple:
        return tuple((r - self.boundary_cells + 1) * self.dx for r in self.res)


@dataclass(frozen=True)
class FluidMaterial:
    """Weakly compressible fluid: pressure from the volume ratio J, ``p = K (1 - J)``.

    Parameters
    ----------
    density:
        Rest density (kg/m^3; kg/m^2 in 2D).
    bulk_modulus:
        K (Pa). The speed of sound is ``sqrt(K / density)``; keep it at least 10x the flow speed
        for a nearly incompressible liquid.
    viscosity:
        Dynamic viscosity (Pa s), 0 for an inviscid fluid.
    tension:
        If False (default) the fluid cannot pull (J is capped at 1, so pressure >= 0), which is
        right for free-surface liquids; if True, J may exceed 1 and the fluid resists expansion.
    """

    density: float = 1000.0
    bulk_modulus: float = 4.0e5
    viscosity: float = 0.0
    tension: bool = False

    def __post_init__(self):
        _check_positive("FluidMaterial.density", self.density)
        _check_positive("FluidMaterial.bulk_modulus", self.bulk_modulus)
        if not (math.isfinite(self.viscosity) and self.viscosity >= 0):
            raise ValueError(f"FluidMaterial.viscosity must be >= 0, got {self.viscosity!r}")

    @property
    def sound_speed(self) -> float:
        """m/s"""
        return math.sqrt(self.bulk_modulus / self.density)


@dataclass(frozen=True)
class ElasticMaterial:
    """Fixed-corotated elastic solid (Stomakhin et al. 2012).

    Parameters
    ----------
    density:
        kg/m^3 (kg/m^2 in 2D).
    youngs_modulus:
        E (Pa).
    poisson_ratio:
        nu, in [0, 0.5).
    """

    density: float = 1000.0
    youngs_modulus: float = 1.0e5
    poisson_ratio: float = 0.2

    def __post_init__(self):
        _check_positive("ElasticMaterial.density", self.density)
        _check_positive("ElasticMaterial.youngs_modulus", self.youngs_modulus)
        if not (0.0 <= self.poisson_ratio < 0.5):
            raise ValueError(f"ElasticMaterial.poisson_ratio must be in [0, 0.5), got {self.poisson_ratio!r}")

    @property
    def lame(self) -> tuple:
        """(mu, lambda) in Pa."""
        e, nu = self.youngs_modulus, self.poisson_ratio
        return e / (2 * (1 + nu)), e * nu / ((1 + nu) * (1 - 2 * nu))

    @property
    def wave_speed(self) -> float:
        """Speed of the P-wave (m/s)."""
        mu, lam = self.lame
        return math.sqrt((lam + 2 * mu) / self.density)


@dataclass(frozen=True)
class SolverConfig:
    """Time stepping and robustness settings.

    Parameters
    ----------
    dt:
        Substep (s).
    substeps:
        MPM substeps per control step; one control step advances ``dt * substeps`` seconds.
    gravity:
        Acceleration (m/s^2) per axis; None means ``-9.81`` along y.
    max_grid_speed:
        Optional clamp on every grid velocity component (m/s), a stabiliser the authors' code
        uses (10 m/s in scoop); None disables it.
    instability_speed:
        A particle faster than this (m/s), or any non-finite value, marks its env as unstable;
        an unstable env is frozen (no longer stepped) and reported until it is reset.
    schedule:
        ``"env_parallel"`` (one thread per env runs all substeps of a control step with plain
        scatter, the fastest CPU schedule when there are at least as many envs as threads),
        ``"private_grids"`` (CPU, fewer envs than threads: each env's particles split between
        threads, each scattering into its own copy of the grid), ``"particle_parallel"`` (one
        launch per phase, atomic scatter over all envs' particles, for GPUs), or ``"auto"``
        (GPU: ``particle_parallel``; CPU: ``private_grids`` for fewer large envs than threads
        with ``rigid_coupling="shared"``, else ``env_parallel``; see
        :func:`fsc_torchrl.sim.solver.resolve_schedule`).
    sort_every:
        Control steps between sorts of each env's fluid by grid cell (an env on its own step
        count since its reset; :meth:`~fsc_torchrl.sim.particles.Particles.sort_pool`): keeps
        particles that are neighbours in space neighbours in memory, which P2G and G2P need to
        hit the cache. 0: never; None: every ``solver.AUTO_SORT_EVERY`` steps for envs of at
        least ``solver.LARGE_ENV_PARTICLES`` particles, never for smaller ones. The order of
        particles changes float sums, not the physics.
    rigid_coupling:
        How rigid bodies and fluid share the grid: ``"shared"`` (one velocity field for all,
        plain MPM; the benchmark tasks are tuned for it) or ``"two_phase"`` (bodies carry their
        own momentum, one shared pressure: bodies 1-3 cells in radius rise about twice as fast,
        nearer to physics). See :mod:`fsc_torchrl.sim.solver`.
    """

    dt: float = 2.0e-4
    substeps: int = 40
    gravity: Optional[Sequence[float]] = None
    max_grid_speed: Optional[float] = None
    instability_speed: float = 100.0
    schedule: str = "auto"
    rigid_coupling: str = "shared"
    sort_every: Optional[int] = None

    def __post_init__(self):
        _check_positive("SolverConfig.dt", self.dt)
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f"SolverConfig.substeps must be a positive integer, got {self.substeps!r}")
        if self.max_grid_speed is not None:
            _check_positive("SolverConfig.max_grid_speed", self.max_grid_speed)
        _check_positive("SolverConfig.instability_speed", self.instability_speed)
        if self.schedule not in SCHEDULES:
            raise ValueError(f"unknown schedule {self.schedule!r}; valid: {SCHEDULES}")
        if self.sort_every is not None and (isinstance(self.sort_every, bool) or not isinstance(self.sort_every, int)
                                            or self.sort_every < 0):
            raise ValueError(f"SolverConfig.sort_every must be an integer >= 0 or None, got {self.sort_every!r}")
        if self.rigid_coupling not in RIGID_COUPLINGS:
            raise ValueError(f"unknown rigid_coupling {self.rigid_coupling!r}; valid: {RIGID_COUPLINGS}")
        if self.gravity is not None:
            g = tuple(float(x) for x in self.gravity)
            if not all(math.isfinite(x) for x in g):
                raise ValueError(f"SolverConfig.gravity must be finite, got {self.gravity!r}")
            object.__setattr__(self, "gravity", g)

    def gravity_vector(self, dim: int) -> tuple:
        if self.gravity is None:
            return (0.0, -9.81) + (0.0,) * (dim - 2)
        if len(self.gravity) != dim:
            raise ValueError(f"SolverConfig.gravity has {len(self.gravity)} entries for a {dim}D domain")
        return tuple(self.gravity)

    @property
    def control_dt(self) -> float:
        """Simulated time of one control step (s)."""
        return self.dt * self.substeps
