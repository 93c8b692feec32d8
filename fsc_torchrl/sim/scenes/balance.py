"""The authors' 3D balance scene, with bodies of any of the balance shapes."""

import math
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from ..config import Domain
from ..geometry import Ball, Box, Cross, Octahedron
from ..scene import Collider, SceneBuilder
from .spec import SceneSpec, body_points

#: the body shapes of the balance tasks (paper section 5.3, Fig. 11)
BODY_SHAPES = ("ball", "cube", "cross", "octahedron")


def equal_volume_shape(kind: str, ball_radius: float, cross_width: float):
    """The 3D shape ``kind`` (:data:`BODY_SHAPES`) with the volume of a ball of ``ball_radius``
    (m), so every shape of one density has the ball's mass. The paper gives no sizes; equal
    mass makes a ball's controller meet the same load on every shape (Table 3's transfer).
    The cross has bars of square section ``cross_width`` (m)."""
    volume = Ball(ball_radius).volume(3)
    if kind == "ball":
        return Ball(ball_radius)
    if kind == "cube":
        half = 0.5 * volume ** (1.0 / 3.0)
        return Box((half, half, half))
    if kind == "octahedron":  # |x| + |y| + |z| <= R has volume 4/3 R^3
        return Octahedron((0.75 * volume) ** (1.0 / 3.0))
    if kind == "cross":  # three bars 2a x w x w overlapping in a w^3 cube: 6 a w^2 - 2 w^3
        w = cross_width
        return Cross(arm=(volume + 2.0 * w**3) / (6.0 * w**2), width=w)
    raise ValueError(f"unknown body shape {kind!r}; valid: {list(BODY_SHAPES)}")

@dataclass(frozen=True)
class BalanceScene(SceneSpec):
    """The authors' 3D balance scene: a spout under heavy bodies (two balls by default) in a thin
    slab of fluid region; the spout fills a pool of reserved fluid particles, fluid leaving the
    region is recycled into the pool. The 3D spout family (balance, transport, music) shares it:
    ``spout_centers`` puts several spouts on the floor (music_double), ``rigid_colliders`` adds
    static boxes that stop the bodies but not the fluid (the music keyboard).

    At ``quality=1``: 80 x 48 x 32 grid (dx 0.02 m), pool of 20 000 particles emitted at dx / 2
    spacing, bodies of ~700 particles (the authors used hollow shells of 700 points; these are
    filled bodies of the same count), dt 2e-4 s x 20 substeps. ``body_shape`` picks one of
    :data:`BODY_SHAPES`, each with the ball's volume (:func:`equal_volume_shape`); each body
    centre is displaced by ``U[-spawn_jitter, spawn_jitter]`` in x and z per draw.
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
    #: m, one centre per spout at reset; None: the one spout at ``spout_center``
    spout_centers: Optional[tuple] = None
    spout_angle: float = 1.5  #: direction (cos a, sin a, 0) (rad from +x towards +y)
    spout_speed: float = 20.0  #: m/s
    spout_radius: float = 0.06  #: m (disc diameter 0.12) at full outflux
    initial_outflux: float = 1.0  #: the disc's radius at reset, as a fraction of spout_radius
    emit_spacing_cells: float = 0.5  #: spacing of emitted particles in grid cells
    base_pool: int = 20000  #: reserved fluid particles at quality 1 (scaled by quality^3)
    #: (lo, hi) (m): fluid leaving it is recycled. The authors' (0.04, 0.04, 0.17)-(1.56, 0.92,
    #: 0.47) lies partly outside our walls (inner faces at 0.06 / 1.54 in x, 0.90 in y), where
    #: fluid would never leave and would film the walls; this box is one cell inside them.
    fluid_region: tuple = ((0.08, 0.07, 0.17), (1.52, 0.88, 0.47))
    # At quality 0.5 (dx 0.04, the balance tasks' "small") the walls' inner faces lie at 0.12 m:
    # the spout then emits inside the floor's boundary layer (which only removes velocity into
    # the floor; the jet leaves it upward) and fluid falling back is recycled through the slab's
    # z faces instead of the floor plane (measured: ~300 of the 2 500 pool particles in flight
    # under the heuristic, 3 600 emitted in 600 steps, none pooling on the floor).
    body_shape: str = "ball"  #: one of BODY_SHAPES
    ball_radius: float = 0.05  #: m; the other shapes have this ball's volume
    cross_width: float = 0.04  #: m, side of the cross's square bars
    ball_density: float = 4.0  #: kg/m^3
    body_centers: tuple = ((0.75, 0.75, 0.32), (0.95, 0.73, 0.32))  #: m, at spawn (before jitter)
    spawn_jitter: float = 0.0  #: m, uniform displacement of each spawn in x and z
    base_ball_particles: int = 700  #: per body at quality 1 (scaled by quality^3)
    #: ((lo), (hi)) boxes (m) acting on the bodies only: fluid passes through them
    rigid_colliders: tuple = ()

    dim = 3
    has_driver = False
    has_spout = True

    @property
    def dx(self) -> float:
        return self.base_dx / self.quality

    def without_recycling(self) -> "BalanceScene":
        """This scene with the fluid region as large as the domain: no fluid ever leaves, so the
        spout empties the pool and every pool particle is simulated (the benchmark's full load)."""
        return replace(self, fluid_region=((0.0, 0.0, 0.0), tuple(self.size)))

    @property
    def n_pool(self) -> int:
        return self._count(self.base_pool)

    @property
    def shape(self):
        """The geometry of every body (:func:`equal_volume_shape`)."""
        return equal_volume_shape(self.body_shape, self.ball_radius, self.cross_width)

    @property
    def domain(self) -> Domain:
        return Domain(self.size, dx=self.dx)

    @property
    def spout_direction(self) -> tuple:
        return (math.cos(self.spout_angle), math.sin(self.spout_angle), 0.0)

    @property
    def spout_starts(self) -> tuple:
        """The centre (m) of every spout at reset."""
        return tuple(tuple(c) for c in self.spout_centers) if self.spout_centers else (tuple(self.spout_center),)

    @property
    def n_spouts(self) -> int:
        return len(self.spout_starts)

    def spout_commands(self, num_envs: int) -> tuple:
        """The reset pose of the spouts for every env, as :meth:`MPMSolver.set_spout_commands`
        arguments ``(center [B, S, 3], direction [B, S, 3], speed [B, S], radius [B, S])``."""
        b, s = int(num_envs), self.n_spouts
        return (np.tile(np.asarray(self.spout_starts, np.float32), (b, 1, 1)),
                np.tile(np.asarray(self.spout_direction, np.float32), (b, s, 1)),
                np.full((b, s), self.spout_speed, np.float32),
                np.full((b, s), self.spout_radius * self.initial_outflux, np.float32))

    def build(self, rng: Optional[np.random.Generator] = None) -> tuple:
        rng = rng if rng is not None else np.random.default_rng()
        sb = SceneBuilder(self.domain, self.fluid, rng=rng, particle_spacing=self.emit_spacing_cells * self.dx)
        shape = self.shape
        for c in self.body_centers:
            c = np.asarray(c, dtype=np.float64)
            if self.spawn_jitter > 0:
                c = c + self.spawn_jitter * (2.0 * rng.random(3) - 1.0) * np.array([1.0, 0.0, 1.0])
            pts, spacing = body_points(shape, c, self.n_ball, 3)
            sb.add_body(pts, density=self.ball_density, spacing=spacing)
        for center in self.spout_starts:
            sb.add_spout(center, self.spout_direction, speed=self.spout_speed,
                         radius=self.spout_radius * self.initial_outflux,
                         spacing=self.emit_spacing_cells * self.dx)
        for lo, hi in self.rigid_colliders:
            sb.add_collider(Collider(lo, hi, materials=("rigid",)))
        sb.reserve_fluid(self.n_pool)
        sb.set_fluid_region(*self.fluid_region)
        return sb.build()

