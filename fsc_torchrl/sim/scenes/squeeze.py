"""Our 2D squeeze tank (paper 5.1; the choices: :mod:`fsc_torchrl.envs.squeeze`)."""

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..config import Domain
from ..geometry import lattice
from ..scene import Collider, SceneBuilder, WallParams
from .spec import UnitSquareWorld, ball_points, box_counts, scaled_int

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
class SqueezeScene(UnitSquareWorld):
    """The squeeze tank (paper 5.1; every choice is ours, see :mod:`fsc_torchrl.envs.squeeze`):
    fluid between movable side walls, floating balls beside a net at the centre bottom.

    The world is the scoop scene's (:class:`UnitSquareWorld`) but for its boundary layer,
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
        cells = scaled_int(self.floor_cells, self.quality, "boundary cells")
        return Domain((self.size, self.size), dx=self.dx, boundary_cells=cells)

    @property
    def n_walls(self) -> int:
        return 1 if self.single_wall else 2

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

