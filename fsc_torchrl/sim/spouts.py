"""Fluid spouts: emit fluid particles through a disc, recycling a fixed per-env pool.

Each control step the spout moves linearly from its previous commanded pose (centre,
direction, speed, radius) to the new one over the substeps. A spout of radius ``r`` and speed
``u`` emits the volume ``area(r) * u * dt`` per substep (``area = 2 r`` in 2D, ``pi r^2`` in
3D); the fractional particle count is carried over so the long-run rate is exact. Particles are
taken from the env's stack of free fluid slots; when it is empty the spout emits nothing (the
remainder is dropped) rather than waiting, so emission can never hang.
"""


import math

import numpy as np
import taichi as ti

from .materials import Material
from .scene import SceneLayout


@ti.data_oriented
class Spouts:
    def __init__(self, layout: SceneLayout, num_envs: int, dt: float, substeps: int, particles):
        self.dim = d = layout.dim
        self.n = len(layout.spouts)
        self.dt, self.substeps = dt, substeps
        self.p = particles
        self.vol = [s.spacing**d for s in layout.spouts]
        self.density = layout.fluid.density
        self.lo = layout.domain.interior_lo
        self.hi = layout.domain.interior_hi
        shape = (num_envs, max(self.n, 1))
        # pose at the start (0) and end (1) of the current control step
        self.center = [ti.Vector.field(d, ti.f32, shape=shape) for _ in range(2)]
        self.direction = [ti.Vector.field(d, ti.f32, shape=shape) for _ in range(2)]
        self.speed = [ti.field(ti.f32, shape=shape) for _ in range(2)]
        self.radius = [ti.field(ti.f32, shape=shape) for _ in range(2)]
        self.carry = ti.field(ti.f32, shape=shape)  # fractional particles owed
        self.emitted = ti.field(ti.i32, shape=shape)  # particles emitted since reset
        self.rng = ti.field(ti.u32, shape=num_envs)

    @ti.func
    def uniform(self, b):
        """xorshift32 per env: deterministic whatever the schedule or thread count."""
        s = self.rng[b]
        s ^= s << 13
        s ^= s >> 17
        s ^= s << 5
        self.rng[b] = s
        return ti.cast(s >> 8, ti.f32) * (1.0 / 16777216.0)

    @ti.func
    def emit(self, b, substep):
        frac = (substep + 1.0) / self.substeps
        for k in ti.static(range(self.n)):
            c = self.center[0][b, k] + frac * (self.center[1][b, k] - self.center[0][b, k])
            dirn = (self.direction[0][b, k] + frac * (self.direction[1][b, k] - self.direction[0][b, k])).normalized()
            u = self.speed[0][b, k] + frac * (self.speed[1][b, k] - self.speed[0][b, k])
            r = self.radius[0][b, k] + frac * (self.radius[1][b, k] - self.radius[0][b, k])
            area = 2.0 * r
            if ti.static(self.dim == 3):
                area = math.pi * r * r
            owed = self.carry[b, k] + area * u * self.dt / self.vol[k]
            n_new = ti.cast(ti.floor(owed), ti.i32)
            self.carry[b, k] = owed - n_new
            # an orthonormal basis of the disc
            e1 = ti.Vector.zero(ti.f32, self.dim)
            e2 = ti.Vector.zero(ti.f32, self.dim)
            if ti.static(self.dim == 2):
                e1 = ti.Vector([-dirn[1], dirn[0]])
            else:
                helper = ti.Vector([1.0, 0.0, 0.0])
                if ti.abs(dirn[0]) > 0.9:
                    helper = ti.Vector([0.0, 1.0, 0.0])
                e1 = dirn.cross(helper).normalized()
                e2 = dirn.cross(e1)
            for _ in range(n_new):
                if self.p.free_top[b] > 0:
                    top = self.p.free_top[b] - 1
                    self.p.free_top[b] = top
                    p = self.p.free_stack[b, top]
                    along = self.uniform(b) * u * self.dt
                    offset = ti.Vector.zero(ti.f32, self.dim)
                    if ti.static(self.dim == 2):
                        offset = (2.0 * self.uniform(b) - 1.0) * r * e1
                    else:
                        rad = r * ti.sqrt(self.uniform(b))
                        phi = 2.0 * math.pi * self.uniform(b)
                        offset = rad * (ti.cos(phi) * e1 + ti.sin(phi) * e2)
                    x = c + along * dirn + offset
                    for a in ti.static(range(self.dim)):
                        x[a] = ti.math.clamp(x[a], self.lo[a], self.hi[a])
                    self.p.x[b, p] = x
                    self.p.v[b, p] = u * dirn
                    self.p.C[b, p] = ti.Matrix.zero(ti.f32, self.dim, self.dim)
                    self.p.J[b, p] = 1.0
                    self.p.vol[b, p] = self.vol[k]
                    self.p.mass[b, p] = self.density * self.vol[k]
                    self.p.mat[b, p] = int(Material.FLUID)
                    self.p.active[b, p] = 1
                    self.emitted[b, k] += 1
                else:
                    self.carry[b, k] = 0.0

    @ti.func
    def settle(self, b):
        """End of a control step: the reached pose is the start of the next one."""
        for k in ti.static(range(self.n)):
            self.center[0][b, k] = self.center[1][b, k]
            self.direction[0][b, k] = self.direction[1][b, k]
            self.speed[0][b, k] = self.speed[1][b, k]
            self.radius[0][b, k] = self.radius[1][b, k]

    @ti.kernel
    def _start_control_step(self, center: ti.types.ndarray(ndim=3), direction: ti.types.ndarray(ndim=3),
                            speed: ti.types.ndarray(ndim=2), radius: ti.types.ndarray(ndim=2)):
        for b, k in ti.ndrange(center.shape[0], self.n):
            for a in ti.static(range(self.dim)):
                self.center[1][b, k][a] = center[b, k, a]
                self.direction[1][b, k][a] = direction[b, k, a]
            self.speed[1][b, k] = speed[b, k]
            self.radius[1][b, k] = radius[b, k]

    def set_commands(self, center, direction, speed, radius) -> None:
        """The pose to reach by the end of the next control step."""
        if self.n:
            self._start_control_step(center, direction, speed, radius)

    @ti.kernel
    def _load(self, ids: ti.types.ndarray(dtype=ti.i32, ndim=1), center: ti.types.ndarray(ndim=3),
              direction: ti.types.ndarray(ndim=3), speed: ti.types.ndarray(ndim=2), radius: ti.types.ndarray(ndim=2),
              seeds: ti.types.ndarray(dtype=ti.u32, ndim=1)):
        for e in range(ids.shape[0]):
            b = ids[e]
            self.rng[b] = seeds[e]
            for k in ti.static(range(self.n)):
                for i in ti.static(range(2)):
                    for a in ti.static(range(self.dim)):
                        self.center[i][b, k][a] = center[e, k, a]
                        self.direction[i][b, k][a] = direction[e, k, a]
                    self.speed[i][b, k] = speed[e, k]
                    self.radius[i][b, k] = radius[e, k]
                self.carry[b, k] = 0.0
                self.emitted[b, k] = 0

    def load(self, ids: np.ndarray, states) -> None:
        # xorshift must not start from 0; mix the seed so nearby seeds give unrelated streams
        seeds = np.array([(s.seed * 2654435761 + 0x9E3779B9) % 2**32 or 1 for s in states], dtype=np.uint32)
        if not self.n:
            return
        st = lambda name: np.ascontiguousarray(np.stack([getattr(s, name) for s in states]), dtype=np.float32)
        self._load(ids, st("spout_center"), st("spout_direction"), st("spout_speed"), st("spout_radius"), seeds)

    def state(self) -> dict:
        n = self.n
        return {
            "center": self.center[1].to_numpy()[:, :n],
            "direction": self.direction[1].to_numpy()[:, :n],
            "speed": self.speed[1].to_numpy()[:, :n],
            "radius": self.radius[1].to_numpy()[:, :n],
            "emitted": self.emitted.to_numpy()[:, :n],
        }
