"""Scene specs: the authors' 2D scoop scene (and a small one), our 2D squeeze tank, the 3D balance scene.

Each scene is a frozen dataclass *spec* whose fields are the scene's constants (units in the
field comments; the 2D scenes use the authors' non-dimensional unit-square world: lengths in
domain units "m", gravity 60 "m/s^2", 2D densities per unit area). A spec builds a layout and a
random initial state from a NumPy generator and gives the matching :class:`SolverConfig`::

    spec = get_scene("paper2d")
    layout, state, config = spec.make(np.random.default_rng(0))
    # or: layout, state, config = make_scene("paper2d", seed=0)

Every state a spec builds has the same layout (particle counts depend only on the spec, never on
the random draw), so a batched solver allocated for one state can be reset with any other.

``quality`` is a resolution factor: the grid has ``quality`` times more nodes per axis, particle
counts grow with ``quality ** dim``, the substep shrinks as ``1 / quality`` and the substeps per
control step grow as ``quality``, so a control step always covers the same simulated time and
the acoustic CFL number stays the same.

Particle sizes are *volume consistent*: a group of ``n`` particles filling a region of volume
``V`` gets ``V / n`` per particle (``spacing = (V / n) ** (1 / dim)``), so bodies and fluid have
exactly their nominal mass whatever the lattice rounding. (The authors' code gave every particle
``(dx / 2) ** 2``, which makes their balls about 2.5 times heavier than ``density * area``.)
"""

import math
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from .config import Domain, ElasticMaterial, FluidMaterial, SolverConfig
from .geometry import Ball, lattice, sample_shape
from .scene import Collider, DriverParams, SceneBuilder, WallParams

# ---------------------------------------------------------------------------------------------
# point helpers
# ---------------------------------------------------------------------------------------------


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


def ball_points(radius: float, center, n_particles: int, dim: int) -> tuple:
    """A regular lattice filling a disc/ball of ``radius`` (m) at ``center`` with the particle
    count closest to ``n_particles``; returns ``(points, spacing)`` with the volume-consistent
    spacing ``(ball volume / count) ** (1 / dim)``. The lattice is symmetric about the centre,
    so the centre of mass is the geometric centre."""
    vol = math.pi * radius**2 if dim == 2 else 4.0 / 3.0 * math.pi * radius**3
    s0 = (vol / n_particles) ** (1.0 / dim)
    best = None
    for s in s0 * np.linspace(0.85, 1.15, 61):
        n = len(sample_shape(Ball(radius), np.zeros(dim), float(s), dim))
        if best is None or abs(n - n_particles) < abs(best[1] - n_particles):
            best = (float(s), n)
    pts = sample_shape(Ball(radius), center, best[0], dim)
    return pts, (vol / len(pts)) ** (1.0 / dim)


# ---------------------------------------------------------------------------------------------
# the spoon
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SpoonGeometry:
    """The authors' U-shaped spoon, in its own frame (x right, y up), origin at the spoon
    centre (its pivot): the free end of the handle, on its top edge.

    ::

        origin
          +---- handle ----+--+             +--+   y = 0
          +----------------+  |   cavity    |  |   y = -thickness
                           |  |  (width x   |  |
                           |  |   depth)    |  |
                           |  +-------------+  |   y = -depth
                           +-------------------+   y = -depth - thickness
          x = 0      handle_length

    The handle (``handle_length`` x ``thickness``) runs along +x from the origin; the left wall
    hangs from its far end; the cavity between the two walls is ``cavity_width`` wide and
    ``cavity_depth`` deep (open at y = 0) and the bottom closes it. All lengths in m.
    """

    handle_length: float = 0.096
    cavity_width: float = 0.128
    cavity_depth: float = 0.16
    thickness: float = 0.012

    def __post_init__(self):
        for name in ("handle_length", "cavity_width", "cavity_depth", "thickness"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"SpoonGeometry.{name} must be positive, got {v!r}")

    def rectangles(self) -> list:
        """The four non-overlapping ``(lo, hi)`` rectangles (m, spoon frame): handle, left
        wall, bottom, right wall."""
        L, W, D, t = self.handle_length, self.cavity_width, self.cavity_depth, self.thickness
        return [
            ((0.0, -t), (L, 0.0)),  # handle
            ((L, -(D + t)), (L + t, 0.0)),  # left wall
            ((L + t, -(D + t)), (L + t + W, -D)),  # bottom
            ((L + t + W, -(D + t)), (L + 2 * t + W, 0.0)),  # right wall
        ]

    @property
    def area(self) -> float:
        """m^2"""
        return sum((hi[0] - lo[0]) * (hi[1] - lo[1]) for lo, hi in self.rectangles())

    @property
    def cavity(self) -> tuple:
        """``(lo, hi)`` of the cavity (m, spoon frame)."""
        L, W, D, t = self.handle_length, self.cavity_width, self.cavity_depth, self.thickness
        return (L + t, -D), (L + t + W, 0.0)

    def points(self, n_particles: int) -> np.ndarray:
        return spoon_points(n_particles, self.handle_length, self.cavity_width, self.cavity_depth, self.thickness)


def spoon_points(n_particles: int = 1536, handle_length: float = 0.096, cavity_width: float = 0.128,
                 cavity_depth: float = 0.16, thickness: float = 0.012) -> np.ndarray:
    """Rest points ``[n, 2]`` (m) of the U-shaped spoon of :class:`SpoonGeometry`, in the spoon's
    frame (origin at the spoon centre: the handle's free end, top edge; cavity opening up).

    Each of the four pieces (handle, walls, bottom) is a regular lattice with the same number of
    layers across the wall thickness and nearly square cells, sized so that the total count is
    close to ``n_particles`` (within a few particles for the default shape). The
    volume-consistent spacing of the result is ``sqrt(SpoonGeometry(...).area / n)``.
    """
    geom = SpoonGeometry(handle_length, cavity_width, cavity_depth, thickness)
    if int(n_particles) != n_particles or n_particles < 4:
        raise ValueError(f"n_particles must be an integer >= 4, got {n_particles!r}")
    s = math.sqrt(geom.area / n_particles)
    layers = max(int(round(thickness / s)), 1)
    rects = geom.rectangles()
    # length of each piece along its long axis (the other axis is the wall thickness)
    lengths = [max(hi[0] - lo[0], hi[1] - lo[1]) for lo, hi in rects]
    along = sum(lengths) * layers / n_particles  # spacing along the pieces
    pts = []
    for (lo, hi), length in zip(rects, lengths):
        n_along = max(int(round(length / along)), 1)
        horizontal = (hi[0] - lo[0]) >= (hi[1] - lo[1])
        counts = (n_along, layers) if horizontal else (layers, n_along)
        pts.append(lattice(lo, hi, counts))
    return np.concatenate(pts)


# ---------------------------------------------------------------------------------------------
# scene specs
# ---------------------------------------------------------------------------------------------


def _scaled_int(base: float, factor: float, name: str) -> int:
    v = base * factor
    if abs(v - round(v)) > 1e-6 * max(1.0, abs(v)) or round(v) < 1:
        raise ValueError(f"{name} = {base} * {factor} = {v} is not a positive integer; choose another quality")
    return int(round(v))


class _SceneSpec:
    """What the scene specs share: time stepping and materials scaled by ``quality``."""

    def _count(self, base: int) -> int:
        """A particle count at quality 1 scaled to this quality (``quality ** dim``)."""
        return int(round(base * self.quality**self.dim))

    @property
    def dt(self) -> float:
        return self.base_dt / self.quality

    @property
    def substeps(self) -> int:
        return _scaled_int(self.base_substeps, self.quality, "substeps")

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
class _UnitSquareWorld(_SceneSpec):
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
        return _scaled_int(self.base_res, self.quality, "grid resolution")

    @property
    def dx(self) -> float:
        return self.size / self.res


@dataclass(frozen=True)
class ScoopScene(_UnitSquareWorld):
    """The authors' 2D scoop scene: a fluid pool in two horizontal slabs with balls between them
    and a kinematic U-shaped spoon (the agent) dropping in from the top.

    ``quality=2`` is the authors' scene (128^2 grid, 24 000 fluid particles, 5 balls of 200
    particles, a spoon of 1 536, dt 2e-4 s x 40 substeps); ``quality=1`` is a 64^2 version with a
    quarter of the particles for CPU training. (World fields: :class:`_UnitSquareWorld`.)
    """

    #: the fluid slabs (lo, hi) (m); each holds half the fluid particles
    fluid_slabs: tuple = (((0.05, 0.05), (0.95, 0.30)), ((0.05, 0.36), (0.95, 0.61)))
    slab_speed: float = 2.0  #: each slab moves horizontally at U[-slab_speed, slab_speed] (m/s)
    base_fluid_particles: int = 6000  #: at quality 1 (scaled by quality^2)
    ball_radius: float = 0.02  #: m
    ball_density: float = 1.8  #: kg/m^2
    ball_centers: tuple = tuple((0.2 + 0.15 * k, 0.33) for k in range(5))  #: m
    #: None: rigid (shape-matched) balls; an ElasticMaterial: soft balls of that material, tracked
    #: as bodies (the authors' "jelly" balls); its density replaces ``ball_density``
    soft_balls: Optional[ElasticMaterial] = None
    base_ball_particles: int = 50  #: per ball at quality 1
    spoon: SpoonGeometry = SpoonGeometry()
    base_spoon_particles: int = 384  #: at quality 1
    spoon_height: float = 0.94  #: y of the spoon centre at reset (m)
    spoon_x_range: tuple = (0.05, 0.6)  #: x of the spoon centre at reset ~ U[lo, hi] (m)
    spoon_velocity: tuple = (0.0, -3.0)  #: spoon velocity at reset (m/s)
    spoon_params: DriverParams = DriverParams(max_speed=3.0, max_angular_speed=6.0, bounce_restitution=0.5,
                                              bounce_spin=0.0, mass_ratio=30.0)
    accel_scale: float = 40.0  #: m/s^2 of commanded linear acceleration per unit action
    angular_accel_scale: float = 80.0  #: rad/s^2 of commanded angular acceleration per unit action

    has_driver = True
    has_spout = False

    # -- derived quantities --------------------------------------------------------------------
    @property
    def n_fluid(self) -> int:
        return self._count(self.base_fluid_particles)

    @property
    def n_ball(self) -> int:
        return self._count(self.base_ball_particles)

    @property
    def n_spoon(self) -> int:
        return self._count(self.base_spoon_particles)

    @property
    def domain(self) -> Domain:
        return Domain((self.size, self.size), dx=self.dx)

    # -- actions -------------------------------------------------------------------------------
    def driver_commands(self, action) -> tuple:
        """Map actions ``[num_envs, 3]`` in [-1, 1] to the solver's driver commands:
        ``(linear_accel [B, 1, 2] (m/s^2), angular_accel [B, 1, 1] (rad/s^2))``."""
        a = np.clip(np.asarray(action, dtype=np.float32).reshape(-1, 3), -1.0, 1.0)
        return (self.accel_scale * a[:, None, :2]).astype(np.float32), \
            (self.angular_accel_scale * a[:, None, 2:3]).astype(np.float32)

    # -- build ---------------------------------------------------------------------------------
    def build(self, rng: Optional[np.random.Generator] = None) -> tuple:
        """``(layout, state)`` with random slab velocities, fluid jitter and spoon position."""
        rng = rng if rng is not None else np.random.default_rng()
        n_slabs = len(self.fluid_slabs)
        per_slab = [self.n_fluid // n_slabs + (i < self.n_fluid % n_slabs) for i in range(n_slabs)]
        # spacing of the first slab: the builder's default spacing (pool padding, if any)
        (lo0, hi0) = self.fluid_slabs[0]
        extent0 = np.subtract(hi0, lo0)
        spacing0 = math.sqrt(np.prod(extent0) / np.prod(box_counts(extent0, per_slab[0])))
        sb = SceneBuilder(self.domain, self.fluid, elastic=self.soft_balls, rng=rng, particle_spacing=spacing0)
        for (lo, hi), n in zip(self.fluid_slabs, per_slab):
            extent = np.subtract(hi, lo)
            counts = box_counts(extent, n)
            pts = lattice(lo, hi, counts, rng, jitter=1.0)
            speed = rng.uniform(-self.slab_speed, self.slab_speed)
            sb.add_fluid(pts, velocity=(speed, 0.0), spacing=math.sqrt(np.prod(extent) / len(pts)))
        for c in self.ball_centers:
            pts, spacing = ball_points(self.ball_radius, c, self.n_ball, 2)
            if self.soft_balls is None:
                sb.add_body(pts, density=self.ball_density, spacing=spacing)
            else:
                sb.add_elastic(pts, spacing=spacing, as_body=True)
        rest = self.spoon.points(self.n_spoon)
        x0 = rng.uniform(*self.spoon_x_range)
        sb.add_driver(rest, (x0, self.spoon_height), self.spoon_params, angle=0.0, velocity=self.spoon_velocity,
                      spacing=math.sqrt(self.spoon.area / len(rest)))
        return sb.build()


def _pair(name: str, value) -> tuple:
    """``(lo, hi)`` floats from ``value``; ValueError naming ``name`` unless finite with lo < hi."""
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (lo, hi), got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"{name} must be finite with lo < hi, got {value!r}")
    return lo, hi


@dataclass(frozen=True)
class SqueezeScene(_UnitSquareWorld):
    """The squeeze tank (paper 5.1; every choice is ours, see :mod:`fsc_torchrl.envs.squeeze`):
    fluid between movable side walls, floating balls beside a net at the centre bottom.

    The world is the scoop scene's (:class:`_UnitSquareWorld`) but for its boundary layer,
    ``floor_cells * quality`` cells, so the floor is at y = 3/64 m at every quality. The fluid
    fills the tank between the open walls to ``fluid_depth``; the balls start at random
    non-overlapping x beside the net, centred on the surface; the net is three static boxes
    that collide with the balls only (posts either side of the interior, a bottom plate).
    Defaults: the double-wall tank at quality 2.
    """

    floor_cells: int = 3  #: boundary layer at quality 1 (cells): the tank's faces lie 3/64 m in
    single_wall: bool = False  #: no right wall: the domain's right wall closes the tank
    left_wall_limits: tuple = (0.06, 0.34)  #: x range of the left wall (m); it starts at lo, at rest
    right_wall_limits: tuple = (0.66, 0.94)  #: x range of the right wall (m); it starts at hi, at rest
    wall_max_speed: float = 1.5  #: wall speed clamp (m/s)
    fluid_depth: float = 0.16  #: fluid depth above the floor with the walls open (m)
    base_fluid_particles: int = 2400  #: fluid particles at quality 1 (x quality^2; ~4 per cell)
    net_center: float = 0.5  #: x of the net's centre (m)
    net_width: float = 0.24  #: interior width of the net between its posts (m)
    net_height: float = 0.28  #: y of the posts' top (m, absolute)
    net_thickness: float = 0.012  #: thickness of the posts and of the bottom plate (m)
    n_balls: int = 5  #: balls in the tank
    ball_radius: float = 0.022  #: m
    ball_density: float = 1.2  #: kg/m^2
    base_ball_particles: int = 50  #: particles per ball at quality 1 (x quality^2)
    ball_gap: float = 0.01  #: least clearance between balls, walls and posts at reset (m)

    has_driver = False
    has_spout = False

    def __post_init__(self):
        for name in ("n_balls", "base_fluid_particles", "base_ball_particles"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        for name in ("wall_max_speed", "fluid_depth", "net_width", "net_thickness", "ball_radius", "ball_density"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite positive number, got {v!r}")
        if not (isinstance(self.ball_gap, (int, float)) and self.ball_gap >= 0):
            raise ValueError(f"ball_gap must be >= 0, got {self.ball_gap!r}")
        for name in ("left_wall_limits", "right_wall_limits"):  # lists (from YAML) become float pairs
            object.__setattr__(self, name, _pair(name, getattr(self, name)))
        floor, ceiling, lo, hi = self.floor, self.ceiling, self.net_lo, self.net_hi
        if not (self.left_wall_limits[0] >= floor and hi < ceiling
                and (self.single_wall or self.right_wall_limits[1] <= ceiling)):
            raise ValueError(f"walls must lie inside the tank [{floor}, {ceiling}]: left_wall_limits="
                             f"{self.left_wall_limits}, right_wall_limits={self.right_wall_limits}")
        if not self.left_wall_limits[1] < lo:
            raise ValueError(f"left_wall_limits {self.left_wall_limits} reach the net (outer face x = {lo:.4f})")
        if not self.single_wall and not self.right_wall_limits[0] > hi:
            raise ValueError(f"right_wall_limits {self.right_wall_limits} reach the net (outer face x = {hi:.4f})")
        if not floor + self.net_thickness + 2 * self.ball_radius < self.net_height < ceiling:
            raise ValueError(f"net_height {self.net_height} must be above the bottom plate plus a ball diameter "
                             f"({floor + self.net_thickness + 2 * self.ball_radius:.4f}) and below {ceiling}")
        if not 2 * self.ball_radius < self.net_width:
            raise ValueError(f"net_width {self.net_width} must exceed a ball diameter {2 * self.ball_radius}")
        if not floor + self.fluid_depth < ceiling:
            raise ValueError(f"fluid_depth {self.fluid_depth} overfills the tank")
        pitch = 2 * self.ball_radius + self.ball_gap
        room = sum(int((b - a) // pitch) + 1 for a, b in self.spawn_segments)
        if room < self.n_balls:
            raise ValueError(f"no room for {self.n_balls} balls of radius {self.ball_radius} beside the net "
                             f"(spawn segments {self.spawn_segments})")

    # -- derived geometry (m) ------------------------------------------------------------------
    @property
    def floor(self) -> float:
        """y of the tank floor: the inner face of the domain's lower wall (also x of its left wall)."""
        return self.floor_cells * self.size / self.base_res

    @property
    def ceiling(self) -> float:
        """y of the top and x of the right domain wall's inner face."""
        return self.size - self.floor

    @property
    def domain(self) -> Domain:
        cells = _scaled_int(self.floor_cells, self.quality, "boundary cells")
        return Domain((self.size, self.size), dx=self.dx, boundary_cells=cells)

    @property
    def n_walls(self) -> int:
        return 1 if self.single_wall else 2

    @property
    def n_fluid(self) -> int:
        return self._count(self.base_fluid_particles)

    @property
    def n_ball(self) -> int:
        return self._count(self.base_ball_particles)

    @property
    def net_lo(self) -> float:
        """x of the left post's outer face."""
        return self.net_center - self.net_width / 2 - self.net_thickness

    @property
    def net_hi(self) -> float:
        """x of the right post's outer face."""
        return self.net_center + self.net_width / 2 + self.net_thickness

    @property
    def net_interior(self) -> tuple:
        """``(lo, hi)`` of the net's interior box: a ball whose centre enters it is in the net."""
        return ((self.net_center - self.net_width / 2, self.floor + self.net_thickness),
                (self.net_center + self.net_width / 2, self.net_height))

    @property
    def fluid_x(self) -> tuple:
        """x range of the fluid at reset (between the open walls)."""
        return self.left_wall_limits[0], (self.ceiling if self.single_wall else self.right_wall_limits[1])

    @property
    def spawn_segments(self) -> list:
        """Non-empty x intervals where a ball centre may start: beside the net, inside the open walls."""
        m = self.ball_radius + self.ball_gap
        x0, x1 = self.fluid_x
        return [(lo, hi) for lo, hi in [(x0 + m, self.net_lo - m), (self.net_hi + m, x1 - m)] if hi >= lo]

    # -- build ---------------------------------------------------------------------------------
    def ball_x(self, rng: np.random.Generator) -> np.ndarray:
        """Random non-overlapping ball centres (x, m): balls drawn uniformly over the spawn
        segments, rejected while closer than 2 r + gap (a fallback spreads them evenly)."""
        segs = self.spawn_segments
        lengths = np.array([hi - lo for lo, hi in segs])
        pitch = 2 * self.ball_radius + self.ball_gap
        for _ in range(200):
            k = rng.choice(len(segs), size=self.n_balls, p=lengths / lengths.sum() if lengths.sum() > 0 else None)
            xs = np.array([rng.uniform(*segs[j]) for j in k])
            if np.all(np.diff(np.sort(xs)) >= pitch):
                return xs
        # dense fallback: evenly spaced slots, randomly assigned
        slots = np.concatenate([lo + pitch * np.arange(int((hi - lo) // pitch) + 1) for lo, hi in segs])
        return rng.permutation(rng.choice(slots, size=self.n_balls, replace=False))

    def build(self, rng: Optional[np.random.Generator] = None) -> tuple:
        """``(layout, state)``: fluid at rest with jitter, balls at random x on its surface, walls open."""
        rng = rng if rng is not None else np.random.default_rng()
        floor = self.floor
        sb = SceneBuilder(self.domain, self.fluid, rng=rng)
        x0, x1 = self.fluid_x
        lo, hi = (x0, floor), (x1, floor + self.fluid_depth)
        extent = np.subtract(hi, lo)
        pts = lattice(lo, hi, box_counts(extent, self.n_fluid), rng, jitter=1.0)
        sb.add_fluid(pts, spacing=math.sqrt(np.prod(extent) / len(pts)))
        y = floor + self.fluid_depth  # balls start with their centre on the surface
        for x in self.ball_x(rng):
            bpts, spacing = ball_points(self.ball_radius, (float(x), y), self.n_ball, 2)
            sb.add_body(bpts, density=self.ball_density, spacing=spacing)
        sb.add_wall(WallParams(axis=0, side="lower", limits=self.left_wall_limits, max_speed=self.wall_max_speed),
                    position=self.left_wall_limits[0])
        if not self.single_wall:
            sb.add_wall(WallParams(axis=0, side="upper", limits=self.right_wall_limits, max_speed=self.wall_max_speed),
                        position=self.right_wall_limits[1])
        (ilo, _), (ihi, top) = self.net_interior
        t = self.net_thickness
        sb.add_collider(Collider((ilo - t, floor), (ilo, top), materials=("rigid",)))  # left post
        sb.add_collider(Collider((ihi, floor), (ihi + t, top), materials=("rigid",)))  # right post
        sb.add_collider(Collider((ilo, floor), (ihi, floor + t), materials=("rigid",)))  # bottom plate
        return sb.build()


@dataclass(frozen=True)
class BalanceScene(_SceneSpec):
    """The authors' 3D balance scene: a spout under two heavy balls in a thin slab of fluid
    region; the spout fills a pool of reserved fluid particles, fluid leaving the region is
    recycled into the pool.

    At ``quality=1``: 80 x 48 x 32 grid (dx 0.02 m), pool of 20 000 particles emitted at dx / 2
    spacing, balls of ~700 particles (the authors used hollow shells of 700 points; these are
    filled balls of the same count), dt 2e-4 s x 20 substeps.
    """

    quality: float = 1.0  #: resolution factor (see the module docstring)
    size: tuple = (1.6, 0.96, 0.64)  #: domain (m), y up
    base_dx: float = 0.02  #: grid spacing at quality 1 (m)
    fluid_density: float = 1.0  #: kg/m^3
    bulk_modulus: float = 800.0  #: Pa; speed of sound 28.3 m/s
    gravity: float = 60.0  #: m/s^2, downward
    base_dt: float = 2.0e-4  #: substep at quality 1 (s); acoustic CFL 0.28
    base_substeps: int = 20  #: substeps per control step at quality 1 (control step 4 ms)
    max_grid_speed: Optional[float] = None  #: grid velocity clamp (m/s), None: off
    #: m; the authors' spout sits at y = 0.06 over a floor at y = 0.02 and removes fluid below
    #: y = 0.04. Our walls' inner faces lie 3 cells in (the floor at y = 0.06), so the spout is
    #: raised to 0.08 and the removal plane to 0.07, keeping "fluid that falls back is recycled
    #: before it can pool on the floor".
    spout_center: tuple = (0.85, 0.08, 0.32)
    spout_angle: float = 1.5  #: direction (cos a, sin a, 0) (rad from +x towards +y)
    spout_speed: float = 20.0  #: m/s
    spout_radius: float = 0.06  #: m (disc diameter 0.12)
    emit_spacing_cells: float = 0.5  #: spacing of emitted particles in grid cells
    base_pool: int = 20000  #: reserved fluid particles at quality 1 (scaled by quality^3)
    #: (lo, hi) (m): fluid leaving it is recycled. The authors' (0.04, 0.04, 0.17)-(1.56, 0.92,
    #: 0.47) lies partly outside our walls (inner faces at 0.06 / 1.54 in x, 0.90 in y), where
    #: fluid would never leave and would film the walls; this box is one cell inside them.
    fluid_region: tuple = ((0.08, 0.07, 0.17), (1.52, 0.88, 0.47))
    ball_radius: float = 0.05  #: m
    ball_density: float = 4.0  #: kg/m^3
    ball_centers: tuple = ((0.75, 0.75, 0.32), (0.95, 0.73, 0.32))  #: m
    base_ball_particles: int = 700  #: per ball at quality 1 (scaled by quality^3)

    dim = 3
    has_driver = False
    has_spout = True

    @property
    def dx(self) -> float:
        return self.base_dx / self.quality

    @property
    def n_pool(self) -> int:
        return self._count(self.base_pool)

    @property
    def n_ball(self) -> int:
        return self._count(self.base_ball_particles)

    @property
    def domain(self) -> Domain:
        return Domain(self.size, dx=self.dx)

    @property
    def spout_direction(self) -> tuple:
        return (math.cos(self.spout_angle), math.sin(self.spout_angle), 0.0)

    def spout_commands(self, num_envs: int) -> tuple:
        """The reset pose of the spout for every env, as :meth:`MPMSolver.set_spout_commands`
        arguments ``(center [B, 1, 3], direction [B, 1, 3], speed [B, 1], radius [B, 1])``."""
        b = int(num_envs)
        return (np.tile(np.asarray(self.spout_center, np.float32), (b, 1, 1)),
                np.tile(np.asarray(self.spout_direction, np.float32), (b, 1, 1)),
                np.full((b, 1), self.spout_speed, np.float32), np.full((b, 1), self.spout_radius, np.float32))

    def build(self, rng: Optional[np.random.Generator] = None) -> tuple:
        rng = rng if rng is not None else np.random.default_rng()
        sb = SceneBuilder(self.domain, self.fluid, rng=rng, particle_spacing=self.emit_spacing_cells * self.dx)
        for c in self.ball_centers:
            pts, spacing = ball_points(self.ball_radius, c, self.n_ball, 3)
            sb.add_body(pts, density=self.ball_density, spacing=spacing)
        sb.add_spout(self.spout_center, self.spout_direction, speed=self.spout_speed, radius=self.spout_radius,
                     spacing=self.emit_spacing_cells * self.dx)
        sb.reserve_fluid(self.n_pool)
        sb.set_fluid_region(*self.fluid_region)
        return sb.build()


SCENES = {
    "paper2d": ScoopScene(quality=2.0),
    "paper3d": BalanceScene(quality=1.0),
    "small2d": ScoopScene(quality=1.0),
}


def get_scene(name: str):
    """The spec registered as ``name`` in :data:`SCENES`."""
    try:
        return SCENES[name]
    except KeyError:
        raise ValueError(f"unknown scene {name!r}; valid: {sorted(SCENES)}") from None


def make_scene(name: str, seed: int = 0, schedule: str = "auto") -> tuple:
    """``(layout, state, solver_config)`` of scene ``name`` with a random state from ``seed``."""
    return get_scene(name).make(np.random.default_rng(seed), schedule=schedule)


__all__ = ["BalanceScene", "SCENES", "ScoopScene", "SpoonGeometry", "SqueezeScene", "ball_points", "box_counts",
           "get_scene", "make_scene", "spoon_points"]
