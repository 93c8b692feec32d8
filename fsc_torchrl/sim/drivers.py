"""Kinematic rigid drivers (the spoon): particles moved by commanded accelerations.

A driver's particles are placed exactly at ``center + R @ rest`` every substep (no drift of
the shape, unlike forward-Euler particle updates) with the rigid velocity ``V + omega x r`` and
the rigid velocity gradient as APIC matrix; they are scattered to the grid as heavy particles
and never updated from it (one-way kinematic coupling).
"""


import numpy as np
import taichi as ti

from .rotations import axis_angle_rotation, cross_product_matrix, rotation_2d
from .scene import SceneLayout, angular_dim


@ti.func
def skew_velocity_gradient(omega, dim: ti.template()):
    """Velocity gradient of a rigid rotation: ``skew(omega)`` (``omega`` has 1 entry in 2D)."""
    g = ti.Matrix.zero(ti.f32, dim, dim)
    if ti.static(dim == 2):
        g = ti.Matrix([[0.0, -omega[0]], [omega[0], 0.0]])
    else:
        g = cross_product_matrix(omega)
    return g


@ti.func
def rotate_offset_velocity(omega, r, dim: ti.template()):
    """``omega x r``."""
    return skew_velocity_gradient(omega, dim) @ r


@ti.func
def rotation_over_step(w, dt):
    """Rotation by the angular velocity ``w`` over ``dt``: the angle ``|w| dt`` about ``w`` (3D)."""
    theta = w.norm() * dt
    r = ti.Matrix.identity(ti.f32, 3)
    if theta > 1e-12:
        r = axis_angle_rotation(w / w.norm(), theta)
    return r


@ti.data_oriented
class Drivers:
    def __init__(self, layout: SceneLayout, num_envs: int, dt: float, particles):
        self.dim = d = layout.dim
        self.adim = angular_dim(d)
        self.specs = layout.drivers
        self.n = len(self.specs)
        self.offsets = layout.driver_offsets
        self.dt = dt
        self.p = particles
        lo = np.array(layout.domain.interior_lo)
        hi = np.array(layout.domain.interior_hi)
        self.bounds = [
            (tuple(s.params.bounds_lo if s.params.bounds_lo is not None else lo),
             tuple(s.params.bounds_hi if s.params.bounds_hi is not None else hi))
            for s in self.specs
        ]
        shape = (num_envs, max(self.n, 1))
        self.center = ti.Vector.field(d, ti.f32, shape=shape)
        self.rotation = ti.Matrix.field(d, d, ti.f32, shape=shape)
        self.angle = ti.field(ti.f32, shape=shape)  # 2D: unbounded angle (rad)
        self.velocity = ti.Vector.field(d, ti.f32, shape=shape)
        self.omega = ti.Vector.field(self.adim, ti.f32, shape=shape)
        self.accel = ti.Vector.field(d, ti.f32, shape=shape)
        self.alpha = ti.Vector.field(self.adim, ti.f32, shape=shape)
        self.rest_lo = ti.Vector.field(d, ti.f32, shape=shape)
        self.rest_hi = ti.Vector.field(d, ti.f32, shape=shape)

    @ti.func
    def update(self, b):
        """Integrate every driver of env ``b`` by one substep and keep it inside its bounds."""
        for k in ti.static(range(self.n)):
            vel = self.velocity[b, k] + self.dt * self.accel[b, k]
            vel = ti.math.clamp(vel, -self.specs[k].params.max_speed, self.specs[k].params.max_speed)
            w = self.omega[b, k] + self.dt * self.alpha[b, k]
            w = ti.math.clamp(w, -self.specs[k].params.max_angular_speed, self.specs[k].params.max_angular_speed)
            c = self.center[b, k] + self.dt * vel
            rot = self.rotation[b, k]
            if ti.static(self.dim == 2):
                self.angle[b, k] += self.dt * w[0]
                rot = rotation_2d(self.angle[b, k])
            else:
                rot = rotation_over_step(w, self.dt) @ rot
                # re-orthonormalise (Gram-Schmidt on the columns) so rounding cannot build up
                c0 = rot[:, 0].normalized()
                c1 = (rot[:, 1] - c0.dot(rot[:, 1]) * c0).normalized()
                c2 = c0.cross(c1)
                rot = ti.Matrix.cols([c0, c1, c2])
            # world bounding box of the rotated rest box, from its 2^d corners
            lo = ti.Vector([1e30] * self.dim)
            hi = ti.Vector([-1e30] * self.dim)
            for corner in ti.static(ti.grouped(ti.ndrange(*([2] * self.dim)))):
                q = ti.Vector.zero(ti.f32, self.dim)
                for a in ti.static(range(self.dim)):
                    if ti.static(corner[a] == 0):
                        q[a] = self.rest_lo[b, k][a]
                    else:
                        q[a] = self.rest_hi[b, k][a]
                pw = c + rot @ q
                lo = ti.min(lo, pw)
                hi = ti.max(hi, pw)
            hit = 0
            for a in ti.static(range(self.dim)):
                if lo[a] < self.bounds[k][0][a]:
                    c[a] += self.bounds[k][0][a] - lo[a]
                    vel[a] = self.specs[k].params.bounce_restitution * ti.abs(vel[a])
                    hit = 1
                elif hi[a] > self.bounds[k][1][a]:
                    c[a] -= hi[a] - self.bounds[k][1][a]
                    vel[a] = -self.specs[k].params.bounce_restitution * ti.abs(vel[a])
                    hit = 1
            if hit:
                w *= self.specs[k].params.bounce_spin
            self.center[b, k] = c
            self.rotation[b, k] = rot
            self.velocity[b, k] = vel
            self.omega[b, k] = w

    @ti.func
    def place_particle(self, b, k: ti.template(), p):
        """Put particle ``p`` of driver ``k`` at its rigid pose with the rigid velocity field."""
        r = self.rotation[b, k] @ self.p.rest[b, p]
        w = self.omega[b, k]
        self.p.x[b, p] = self.center[b, k] + r
        self.p.v[b, p] = self.velocity[b, k] + rotate_offset_velocity(w, r, self.dim)
        self.p.C[b, p] = skew_velocity_gradient(w, self.dim)

    @ti.func
    def place_all(self, b):
        for k in ti.static(range(self.n)):
            for p in range(self.offsets[k], self.offsets[k] + self.specs[k].n_particles):
                self.place_particle(b, k, p)

    @ti.kernel
    def _load(self, ids: ti.types.ndarray(dtype=ti.i32, ndim=1), center: ti.types.ndarray(ndim=3),
              rotation: ti.types.ndarray(ndim=4), angle: ti.types.ndarray(ndim=2), vel: ti.types.ndarray(ndim=3),
              omega: ti.types.ndarray(ndim=3), rest: ti.types.ndarray(ndim=3)):
        for e in range(ids.shape[0]):
            b = ids[e]
            for k in ti.static(range(self.n)):
                for i in ti.static(range(self.dim)):
                    self.center[b, k][i] = center[e, k, i]
                    self.velocity[b, k][i] = vel[e, k, i]
                    for j in ti.static(range(self.dim)):
                        self.rotation[b, k][i, j] = rotation[e, k, i, j]
                for i in ti.static(range(self.adim)):
                    self.omega[b, k][i] = omega[e, k, i]
                self.angle[b, k] = angle[e, k]
                self.accel[b, k] = ti.Vector.zero(ti.f32, self.dim)
                self.alpha[b, k] = ti.Vector.zero(ti.f32, self.adim)
                lo = ti.Vector([1e30] * self.dim)
                hi = ti.Vector([-1e30] * self.dim)
                off = ti.static(self.offsets[k])
                for p in range(self.specs[k].n_particles):
                    q = ti.Vector.zero(ti.f32, self.dim)
                    for i in ti.static(range(self.dim)):
                        q[i] = rest[e, off - self.offsets[0] + p, i]
                    self.p.rest[b, off + p] = q
                    lo = ti.min(lo, q)
                    hi = ti.max(hi, q)
                self.rest_lo[b, k] = lo
                self.rest_hi[b, k] = hi
                for p in range(off, off + self.specs[k].n_particles):
                    self.place_particle(b, k, p)

    def load(self, ids: np.ndarray, states) -> None:
        if not self.n:
            return
        st = lambda name: np.ascontiguousarray(np.stack([getattr(s, name) for s in states]), dtype=np.float32)
        self._load(ids, st("driver_center"), st("driver_rotation"), st("driver_angle"), st("driver_velocity"),
                   st("driver_omega"), st("driver_rest"))

    @ti.kernel
    def _set_commands(self, accel: ti.types.ndarray(ndim=3), alpha: ti.types.ndarray(ndim=3)):
        for b, k in ti.ndrange(accel.shape[0], self.n):
            for i in ti.static(range(self.dim)):
                self.accel[b, k][i] = accel[b, k, i]
            for i in ti.static(range(self.adim)):
                self.alpha[b, k][i] = alpha[b, k, i]

    def set_commands(self, accel, alpha) -> None:
        if self.n:
            self._set_commands(accel, alpha)

    def state(self) -> dict:
        n = self.n
        out = {
            "center": self.center.to_numpy()[:, :n],
            "rotation": self.rotation.to_numpy()[:, :n],
            "velocity": self.velocity.to_numpy()[:, :n],
            "angular_velocity": self.omega.to_numpy()[:, :n],
        }
        if self.dim == 2:
            out["angle"] = self.angle.to_numpy()[:, :n]
        return out
