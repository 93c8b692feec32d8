"""The authors' 2D scoop scene."""

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..config import Domain, ElasticMaterial
from ..geometry import lattice
from ..scene import DriverParams, SceneBuilder
from .spec import UnitSquareWorld, ball_points, box_counts
from .spoon import SpoonGeometry

@dataclass(frozen=True)
class ScoopScene(UnitSquareWorld):
    """The authors' 2D scoop scene: a fluid pool in two horizontal slabs with balls between them
    and a kinematic U-shaped spoon (the agent) dropping in from the top.

    ``quality=2`` is the authors' scene (128^2 grid, 24 000 fluid particles, 5 balls of 200
    particles, a spoon of 1 536, dt 2e-4 s x 40 substeps); ``quality=1`` is a 64^2 version with a
    quarter of the particles for CPU training. (World fields: :class:`UnitSquareWorld`.)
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

