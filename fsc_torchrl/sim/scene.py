"""Scene description: the fixed layout a solver is built for, and per-env initial states.

A :class:`SceneLayout` is what every env of a batch shares and what fields are sized by: the
domain, the materials, the particle capacity per env, the bodies and drivers (particle counts
and parameters), walls, spouts and colliders. A :class:`SceneState` is one env's initial
condition for that layout (positions, velocities, masses, which particles are active, driver,
wall and spout poses). Tasks build both with a :class:`SceneBuilder`; a new random state per
reset must have the same layout.

Particles of an env are stored in this order: rigid/soft bodies (body ``k`` occupies a fixed
index range), kinematic driver particles, then free particles (fluid and elastic) including the
inactive pool that spouts emit from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .config import Domain, ElasticMaterial, FluidMaterial
from .materials import Material


@dataclass(frozen=True)
class BodySpec:
    """A tracked group of particles: ``rigid`` bodies are shape-matched every substep, soft
    ones (elastic) are only tracked (centre of mass, mean velocity)."""

    n_particles: int
    rigid: bool = True


@dataclass(frozen=True)
class DriverParams:
    """A kinematic rigid driver (e.g. the spoon), moved by commanded accelerations.

    Parameters
    ----------
    max_speed:
        Clamp on each velocity component (m/s).
    max_angular_speed:
        Clamp on each angular velocity component (rad/s).
    bounds_lo, bounds_hi:
        Box (m) that the driver's rest bounding box must stay inside, or None for the domain
        interior. On contact the normal velocity is reflected inward, scaled by
        ``bounce_restitution``, the angular velocity is multiplied by ``bounce_spin``, and the
        driver is moved back inside.
    mass_ratio:
        Mass of a driver particle relative to a fluid particle of the same volume. Driver
        particles dominate the grid velocity where they are (one-way kinematic coupling).
    """

    max_speed: float = math.inf
    max_angular_speed: float = math.inf
    bounds_lo: Optional[tuple] = None
    bounds_hi: Optional[tuple] = None
    bounce_restitution: float = 0.5
    bounce_spin: float = 0.0
    mass_ratio: float = 30.0


@dataclass(frozen=True)
class DriverSpec:
    n_particles: int
    params: DriverParams


@dataclass(frozen=True)
class WallParams:
    """A moving kinematic wall: a plane normal to ``axis`` at a commanded position.

    ``side="lower"`` means the solid occupies coordinates below the wall's position (a left
    wall pushing to +x), ``"upper"`` above it. The wall's acceleration is commanded; its speed
    is clamped to ``max_speed`` (m/s) and its position to ``limits`` (m), where it stops.
    """

    axis: int
    side: str
    limits: tuple
    max_speed: float = math.inf

    def __post_init__(self):
        if self.side not in ("lower", "upper"):
            raise ValueError(f"WallParams.side must be 'lower' or 'upper', got {self.side!r}")
        lo, hi = self.limits
        if not lo <= hi:
            raise ValueError(f"WallParams.limits must be (lo, hi) with lo <= hi, got {self.limits!r}")


@dataclass(frozen=True)
class Collider:
    """A static axis-aligned box (m) that acts only on the listed materials.

    Free particles of those materials are pushed out to the nearest face and lose their inward
    velocity; a rigid body (if ``rigid`` is listed) is moved out as a whole and loses its inward
    velocity. Other materials pass through (the squeeze net catches balls, not fluid).
    """

    lo: tuple
    hi: tuple
    materials: tuple = ("rigid",)

    def __post_init__(self):
        object.__setattr__(self, "lo", tuple(float(x) for x in self.lo))
        object.__setattr__(self, "hi", tuple(float(x) for x in self.hi))
        if len(self.lo) != len(self.hi) or any(h <= l for l, h in zip(self.lo, self.hi)):
            raise ValueError(f"Collider box is empty: lo={self.lo} hi={self.hi}")
        mats = tuple(Material.parse(m) for m in self.materials)
        if Material.DRIVER in mats:
            raise ValueError("a Collider cannot act on driver particles (they are kinematic)")
        object.__setattr__(self, "materials", mats)

    @property
    def mask(self) -> int:
        return sum(1 << int(m) for m in self.materials)


@dataclass(frozen=True)
class SpoutParams:
    """A fluid emitter: fluid enters through a disc (a segment in 2D) of commanded centre,
    direction, radius and speed, drawn from the env's pool of inactive fluid particles.

    ``spacing`` (m) is the spacing of emitted particles; each stands for ``spacing ** dim`` of
    fluid. Emission stops (never blocks) when the pool is empty.
    """

    spacing: float


@dataclass(frozen=True)
class SceneLayout:
    """What all envs of a batch share; a solver is allocated for one layout."""

    domain: Domain
    fluid: FluidMaterial
    elastic: Optional[ElasticMaterial]
    capacity: int
    bodies: tuple = ()
    drivers: tuple = ()
    walls: tuple = ()
    spouts: tuple = ()
    colliders: tuple = ()
    fluid_region: Optional[tuple] = None  #: (lo, hi) box (m); fluid leaving it is removed

    @property
    def dim(self) -> int:
        return self.domain.dim

    @property
    def body_offsets(self) -> list:
        offs, o = [], 0
        for b in self.bodies:
            offs.append(o)
            o += b.n_particles
        return offs

    @property
    def n_body_particles(self) -> int:
        return sum(b.n_particles for b in self.bodies)

    @property
    def driver_offsets(self) -> list:
        offs, o = [], self.n_body_particles
        for d in self.drivers:
            offs.append(o)
            o += d.n_particles
        return offs

    @property
    def free_start(self) -> int:
        """Index of the first free (fluid/elastic) particle."""
        return self.n_body_particles + sum(d.n_particles for d in self.drivers)


@dataclass
class SceneState:
    """One env's initial condition (NumPy arrays, float32 unless noted).

    ``x``, ``v`` ``[N, dim]``; ``mass``, ``volume`` ``[N]``; ``material`` ``[N]`` (int32,
    :class:`Material`); ``active`` ``[N]`` (bool); ``driver_rest`` ``[n_driver_particles, dim]``
    offsets in each driver's frame; driver pose ``driver_center`` ``[ND, dim]``,
    ``driver_angle`` ``[ND]`` (2D) / ``driver_rotation`` ``[ND, 3, 3]`` (3D),
    ``driver_velocity`` ``[ND, dim]``, ``driver_omega`` ``[ND, 1 or 3]``; ``wall_position``,
    ``wall_velocity`` ``[NW]``; spouts ``spout_center`` ``[NS, dim]``, ``spout_direction``
    ``[NS, dim]``, ``spout_speed``, ``spout_radius`` ``[NS]``; ``seed`` for emission.
    """

    layout: SceneLayout
    x: np.ndarray
    v: np.ndarray
    mass: np.ndarray
    volume: np.ndarray
    material: np.ndarray
    active: np.ndarray
    driver_rest: np.ndarray
    driver_center: np.ndarray
    driver_rotation: np.ndarray
    driver_angle: np.ndarray
    driver_velocity: np.ndarray
    driver_omega: np.ndarray
    wall_position: np.ndarray
    wall_velocity: np.ndarray
    spout_center: np.ndarray
    spout_direction: np.ndarray
    spout_speed: np.ndarray
    spout_radius: np.ndarray
    seed: int = 0


def angular_dim(dim: int) -> int:
    return 1 if dim == 2 else 3


class SceneBuilder:
    """Collects the pieces of a scene and builds its layout and one initial state.

    Example
    -------
    >>> from fsc_torchrl.sim import Domain, FluidMaterial, SceneBuilder, geometry
    >>> sb = SceneBuilder(Domain((1.0, 1.0), dx=1 / 64), FluidMaterial(density=1.0, bulk_modulus=400.0))
    >>> sb.add_fluid_box((0.1, 0.1), (0.9, 0.4))
    >>> k = sb.add_body(geometry.sample_shape(geometry.Ball(0.05), (0.5, 0.6), 1 / 128, 2), density=0.5)
    >>> layout, state = sb.build()
    """

    def __init__(self, domain: Domain, fluid: FluidMaterial, elastic: Optional[ElasticMaterial] = None,
                 rng: Optional[np.random.Generator] = None, particle_spacing: Optional[float] = None):
        self.domain = domain
        self.fluid = fluid
        self.elastic = elastic
        self.dim = domain.dim
        self.rng = rng
        self.spacing = particle_spacing or domain.dx / 2
        self._bodies = []  # (spec, x, v, mass, volume, material)
        self._drivers = []  # (spec, rest, center, rotation, angle, velocity, omega, mass, volume)
        self._free = []  # (x, v, mass, volume, material)
        self._reserve = 0
        self._walls = []  # (params, position, velocity)
        self._spouts = []  # (params, center, direction, speed, radius)
        self._colliders = []
        self._fluid_region = None

    # -- pieces -------------------------------------------------------------------------------
    def _points(self, pts) -> np.ndarray:
        pts = np.asarray(pts, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != self.dim or len(pts) == 0:
            raise ValueError(f"expected a non-empty [n, {self.dim}] point array, got shape {pts.shape}")
        lo, hi = np.array(self.domain.interior_lo), np.array(self.domain.interior_hi)
        if np.any(pts < lo) or np.any(pts > hi):
            raise ValueError(
                f"points outside the domain interior {lo.tolist()}..{hi.tolist()}: "
                f"min {pts.min(0).tolist()}, max {pts.max(0).tolist()}"
            )
        return pts

    def _vel(self, velocity, n):
        v = np.broadcast_to(np.asarray(velocity if velocity is not None else 0.0, dtype=np.float64), (n, self.dim))
        return np.array(v)

    def add_fluid(self, points, velocity=None, spacing: Optional[float] = None):
        """Fluid particles at ``points`` (m) with ``velocity`` (m/s, one vector or one per point)."""
        pts = self._points(points)
        vol = (spacing or self.spacing) ** self.dim
        self._free.append((pts, self._vel(velocity, len(pts)), np.full(len(pts), self.fluid.density * vol),
                           np.full(len(pts), vol), np.full(len(pts), int(Material.FLUID))))

    def add_fluid_box(self, lo, hi, velocity=None, jitter: float = 1.0):
        """Fill a box with fluid on a jittered lattice at the builder's particle spacing."""
        from .geometry import jittered_lattice

        self.add_fluid(jittered_lattice(lo, hi, self.spacing, self.rng, jitter if self.rng is not None else 0.0),
                       velocity)

    def add_elastic(self, points, velocity=None, spacing: Optional[float] = None, as_body: bool = False):
        """Elastic solid particles; with ``as_body`` the group is tracked as a soft body."""
        if self.elastic is None:
            raise ValueError("add_elastic needs an ElasticMaterial given to the SceneBuilder")
        pts = self._points(points)
        vol = (spacing or self.spacing) ** self.dim
        arrays = (pts, self._vel(velocity, len(pts)), np.full(len(pts), self.elastic.density * vol),
                  np.full(len(pts), vol), np.full(len(pts), int(Material.ELASTIC)))
        if as_body:
            self._bodies.append((BodySpec(len(pts), rigid=False),) + arrays)
            return len(self._bodies) - 1
        self._free.append(arrays)
        return None

    def add_body(self, points, density: float, velocity=None, angular_velocity=None,
                 spacing: Optional[float] = None) -> int:
        """A rigid body (kept rigid by shape matching) from particle positions (m).

        ``density`` in kg/m^3 (kg/m^2 in 2D); ``angular_velocity`` in rad/s (scalar in 2D).
        Returns the body index.
        """
        if not density > 0:
            raise ValueError(f"body density must be positive, got {density!r}")
        pts = self._points(points)
        vol = (spacing or self.spacing) ** self.dim
        v = self._vel(velocity, len(pts))
        if angular_velocity is not None:
            r = pts - pts.mean(axis=0)
            w = np.asarray(angular_velocity, dtype=np.float64)
            v = v + (np.stack([-w * r[:, 1], w * r[:, 0]], axis=1) if self.dim == 2 else np.cross(w, r))
        self._bodies.append((BodySpec(len(pts), rigid=True), pts, v, np.full(len(pts), density * vol),
                             np.full(len(pts), vol), np.full(len(pts), int(Material.RIGID))))
        return len(self._bodies) - 1

    def add_driver(self, rest_points, center, params: DriverParams = DriverParams(), angle: float = 0.0,
                   rotation=None, velocity=None, angular_velocity=None, spacing: Optional[float] = None) -> int:
        """A kinematic rigid driver from particle offsets (m) in its own frame, placed at
        ``center`` with ``angle`` (2D, rad) or ``rotation`` (3D matrix). Returns its index."""
        rest = np.asarray(rest_points, dtype=np.float64)
        if rest.ndim != 2 or rest.shape[1] != self.dim or len(rest) == 0:
            raise ValueError(f"driver rest points must be [n, {self.dim}], got {rest.shape}")
        a = angular_dim(self.dim)
        if self.dim == 2:
            c, s = math.cos(angle), math.sin(angle)
            rot = np.array([[c, -s], [s, c]])
        else:
            rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
        vol = (spacing or self.spacing) ** self.dim
        mass = params.mass_ratio * self.fluid.density * vol
        vel = np.zeros(self.dim) if velocity is None else np.asarray(velocity, dtype=np.float64)
        omega = np.zeros(a) if angular_velocity is None else np.atleast_1d(np.asarray(angular_velocity, dtype=np.float64))
        self._drivers.append((DriverSpec(len(rest), params), rest, np.asarray(center, dtype=np.float64), rot,
                              float(angle), vel, omega, mass, vol))
        return len(self._drivers) - 1

    def add_wall(self, params: WallParams, position: float, velocity: float = 0.0) -> int:
        if not 0 <= params.axis < self.dim:
            raise ValueError(f"WallParams.axis {params.axis} out of range for a {self.dim}D domain")
        if not params.limits[0] <= position <= params.limits[1]:
            raise ValueError(f"wall position {position} outside its limits {params.limits}")
        self._walls.append((params, float(position), float(velocity)))
        return len(self._walls) - 1

    def add_spout(self, center, direction, speed: float, radius: float, spacing: Optional[float] = None) -> int:
        """A fluid spout: emits ``speed`` (m/s) along ``direction`` through a disc of ``radius`` (m)."""
        d = np.asarray(direction, dtype=np.float64)
        if d.shape != (self.dim,) or not np.linalg.norm(d) > 0:
            raise ValueError(f"spout direction must be a non-zero {self.dim}-vector, got {direction!r}")
        self._spouts.append((SpoutParams(spacing or self.spacing), np.asarray(center, dtype=np.float64),
                             d / np.linalg.norm(d), float(speed), float(radius)))
        return len(self._spouts) - 1

    def add_collider(self, collider: Collider):
        if len(collider.lo) != self.dim:
            raise ValueError(f"Collider box has {len(collider.lo)} coordinates for a {self.dim}D domain")
        self._colliders.append(collider)

    def reserve_fluid(self, n: int):
        """Add ``n`` inactive fluid slots to the pool that spouts emit from."""
        self._reserve += int(n)

    def set_fluid_region(self, lo, hi):
        """Fluid leaving the box ``[lo, hi]`` (m) is removed and returns to the pool."""
        self._fluid_region = (tuple(float(x) for x in lo), tuple(float(x) for x in hi))

    # -- build --------------------------------------------------------------------------------
    def build(self, capacity: Optional[int] = None):
        """Return ``(layout, state)``; ``capacity`` fixes the particle count per env (at least
        the particles added plus the reserve) so that states of different fill share a layout."""
        d = self.dim
        groups = [g[1:] for g in self._bodies]
        drivers_x = []
        for spec, rest, center, rot, angle, vel, omega, mass, vol in self._drivers:
            n = len(rest)
            drivers_x.append((rest @ rot.T + center, np.zeros((n, d)), np.full(n, mass), np.full(n, vol),
                              np.full(n, int(Material.DRIVER))))
        arrays = groups + drivers_x + list(self._free)
        used = sum(len(a[0]) for a in arrays)
        needed = used + self._reserve
        if capacity is None:
            capacity = needed
        if capacity < needed:
            raise ValueError(f"capacity {capacity} is smaller than the {needed} particles of the scene")
        n_pad = capacity - used
        center = np.array(self.domain.size) / 2
        fluid_vol = self.spacing**d
        pad = (np.tile(center, (n_pad, 1)), np.zeros((n_pad, d)), np.full(n_pad, self.fluid.density * fluid_vol),
               np.full(n_pad, fluid_vol), np.full(n_pad, int(Material.FLUID)))
        cat = lambda i, dtype: np.concatenate([a[i] for a in arrays] + [pad[i]]).astype(dtype)
        active = np.zeros(capacity, dtype=bool)
        active[:used] = True
        layout = SceneLayout(
            domain=self.domain, fluid=self.fluid, elastic=self.elastic,
            capacity=int(capacity), bodies=tuple(g[0] for g in self._bodies),
            drivers=tuple(g[0] for g in self._drivers), walls=tuple(w[0] for w in self._walls),
            spouts=tuple(s[0] for s in self._spouts), colliders=tuple(self._colliders),
            fluid_region=self._fluid_region,
        )
        a = angular_dim(d)
        nd, nw, ns = len(self._drivers), len(self._walls), len(self._spouts)
        f32 = np.float32
        state = SceneState(
            layout=layout, x=cat(0, f32), v=cat(1, f32), mass=cat(2, f32), volume=cat(3, f32),
            material=cat(4, np.int32), active=active,
            driver_rest=(np.concatenate([g[1] for g in self._drivers]).astype(f32) if nd else np.zeros((0, d), f32)),
            driver_center=np.array([g[2] for g in self._drivers], dtype=f32).reshape(nd, d),
            driver_rotation=np.array([g[3] for g in self._drivers], dtype=f32).reshape(nd, d, d),
            driver_angle=np.array([g[4] for g in self._drivers], dtype=f32).reshape(nd),
            driver_velocity=np.array([g[5] for g in self._drivers], dtype=f32).reshape(nd, d),
            driver_omega=np.array([g[6] for g in self._drivers], dtype=f32).reshape(nd, a),
            wall_position=np.array([w[1] for w in self._walls], dtype=f32).reshape(nw),
            wall_velocity=np.array([w[2] for w in self._walls], dtype=f32).reshape(nw),
            spout_center=np.array([s[1] for s in self._spouts], dtype=f32).reshape(ns, d),
            spout_direction=np.array([s[2] for s in self._spouts], dtype=f32).reshape(ns, d),
            spout_speed=np.array([s[3] for s in self._spouts], dtype=f32).reshape(ns),
            spout_radius=np.array([s[4] for s in self._spouts], dtype=f32).reshape(ns),
            seed=int(self.rng.integers(2**31)) if self.rng is not None else 0,
        )
        return layout, state
