"""Rigid bodies kept rigid by shape matching (Mueller et al. 2005), momentum-conserving.

After every grid-to-particle transfer, each rigid body's particles are projected onto the best
rigid motion of the body:

- centre of mass ``c = sum m x / M`` and velocity ``V = sum m v / M``;
- rotation ``R = polar(sum m (x - c) q^T)``, with rest offsets ``q`` from the body's centre of
  mass at reset (the matrix is divided by ``sum m |q|^2`` first: Taichi's f32 SVD fails on
  tiny entries);
- angular velocity ``omega = I^-1 L`` with the angular momentum ``L = sum m (x - c) x v`` and
  the rotated rest inertia ``I = R I_0 R^T``;
- particles get ``x = c + R q``, ``v = V + omega x R q`` and the rigid velocity gradient as
  APIC matrix.

So linear and angular momentum of each body are preserved by the projection and no elastic
stress can build up (the authors' code projects positions only). Bodies that a material-aware
collider touches are then moved out of it as a whole and lose their inward velocity.
Soft (elastic) bodies are only tracked: the same statistics, no projection.
"""


import numpy as np
import taichi as ti

from .drivers import rotate_offset_velocity, skew_velocity_gradient
from .materials import polar_rotation
from .scene import SceneLayout, angular_dim


@ti.func
def cross(r, v, dim: ti.template()):
    """``r x v`` as a 1-vector in 2D, a 3-vector in 3D."""
    out = ti.Vector.zero(ti.f32, 1 if dim == 2 else 3)
    if ti.static(dim == 2):
        out = ti.Vector([r[0] * v[1] - r[1] * v[0]])
    else:
        out = r.cross(v)
    return out


@ti.data_oriented
class RigidBodies:
    def __init__(self, layout: SceneLayout, num_envs: int, particles, colliders):
        self.dim = d = layout.dim
        self.adim = a = angular_dim(d)
        self.specs = layout.bodies
        self.n = len(self.specs)
        self.offsets = layout.body_offsets
        self.p = particles
        self.colliders = colliders
        shape = (num_envs, max(self.n, 1))
        self.com = ti.Vector.field(d, ti.f32, shape=shape)
        self.rotation = ti.Matrix.field(d, d, ti.f32, shape=shape)
        self.velocity = ti.Vector.field(d, ti.f32, shape=shape)
        self.omega = ti.Vector.field(a, ti.f32, shape=shape)
        self.mass = ti.field(ti.f32, shape=shape)
        self.inertia_inv = ti.Matrix.field(a, a, ti.f32, shape=shape)  # rest frame
        self.scale = ti.field(ti.f32, shape=shape)  # sum m |q|^2

    @ti.func
    def _fit(self, b, k: ti.template()):
        """Best rigid motion (c, V, R, omega) of body ``k``'s current particles."""
        start = ti.static(self.offsets[k])
        stop = ti.static(self.offsets[k] + self.specs[k].n_particles)
        m_sum = 0.0
        mx = ti.Vector.zero(ti.f32, self.dim)
        mv = ti.Vector.zero(ti.f32, self.dim)
        for p in range(start, stop):
            m = self.p.mass[b, p]
            m_sum += m
            mx += m * self.p.x[b, p]
            mv += m * self.p.v[b, p]
        c = mx / m_sum
        vel = mv / m_sum
        a_pq = ti.Matrix.zero(ti.f32, self.dim, self.dim)
        ang = ti.Vector.zero(ti.f32, self.adim)
        for p in range(start, stop):
            m = self.p.mass[b, p]
            r = self.p.x[b, p] - c
            a_pq += m * r.outer_product(self.p.rest[b, p])
            ang += m * cross(r, self.p.v[b, p] - vel, self.dim)
        rot = polar_rotation(a_pq / self.scale[b, k])
        omega = ti.Vector.zero(ti.f32, self.adim)
        if ti.static(self.dim == 2):
            omega = self.inertia_inv[b, k] @ ang
        else:
            omega = rot @ self.inertia_inv[b, k] @ rot.transpose() @ ang
        return c, vel, rot, omega

    @ti.func
    def _store(self, b, k: ti.template(), c, vel, rot, omega):
        self.com[b, k] = c
        self.velocity[b, k] = vel
        self.rotation[b, k] = rot
        self.omega[b, k] = omega

    @ti.func
    def project(self, b, k: ti.template()):
        start = ti.static(self.offsets[k])
        stop = ti.static(self.offsets[k] + self.specs[k].n_particles)
        c, vel, rot, omega = self._fit(b, k)
        if ti.static(self.colliders.acts_on_rigid):
            push_lo = ti.Vector.zero(ti.f32, self.dim)
            push_hi = ti.Vector.zero(ti.f32, self.dim)
            for p in range(start, stop):
                self.colliders.rigid_penetration(c + rot @ self.p.rest[b, p], push_lo, push_hi)
            for a in ti.static(range(self.dim)):
                c[a] += push_hi[a] - push_lo[a]
                if push_lo[a] > 0.0:
                    vel[a] = ti.min(vel[a], 0.0)
                if push_hi[a] > 0.0:
                    vel[a] = ti.max(vel[a], 0.0)
        grad = skew_velocity_gradient(omega, self.dim)
        for p in range(start, stop):
            r = rot @ self.p.rest[b, p]
            self.p.x[b, p] = c + r
            self.p.v[b, p] = vel + rotate_offset_velocity(omega, r, self.dim)
            self.p.C[b, p] = grad
        self._store(b, k, c, vel, rot, omega)

    @ti.func
    def project_all(self, b):
        for k in ti.static(range(self.n)):
            if ti.static(self.specs[k].rigid):
                self.project(b, k)

    @ti.func
    def track_soft(self, b):
        for k in ti.static(range(self.n)):
            if ti.static(not self.specs[k].rigid):
                c, vel, rot, omega = self._fit(b, k)
                self._store(b, k, c, vel, rot, omega)

    @ti.func
    def init_body(self, b, k: ti.template()):
        """Rest shape = the loaded positions relative to their centre of mass (R = I)."""
        start = ti.static(self.offsets[k])
        stop = ti.static(self.offsets[k] + self.specs[k].n_particles)
        m_sum = 0.0
        mx = ti.Vector.zero(ti.f32, self.dim)
        for p in range(start, stop):
            m_sum += self.p.mass[b, p]
            mx += self.p.mass[b, p] * self.p.x[b, p]
        c = mx / m_sum
        scale = 0.0
        inertia = ti.Matrix.zero(ti.f32, self.adim, self.adim)
        for p in range(start, stop):
            q = self.p.x[b, p] - c
            m = self.p.mass[b, p]
            self.p.rest[b, p] = q
            scale += m * q.norm_sqr()
            if ti.static(self.dim == 2):
                inertia[0, 0] += m * q.norm_sqr()
            else:
                inertia += m * (q.norm_sqr() * ti.Matrix.identity(ti.f32, 3) - q.outer_product(q))
        self.mass[b, k] = m_sum
        self.scale[b, k] = scale
        self.inertia_inv[b, k] = inertia.inverse()
        self.rotation[b, k] = ti.Matrix.identity(ti.f32, self.dim)
        c2, vel, rot, omega = self._fit(b, k)
        self._store(b, k, c2, vel, rot, omega)

    @ti.kernel
    def _load(self, ids: ti.types.ndarray(dtype=ti.i32, ndim=1)):
        for e in range(ids.shape[0]):
            for k in ti.static(range(self.n)):
                self.init_body(ids[e], k)
                if ti.static(self.specs[k].rigid):
                    self.project(ids[e], k)

    def load(self, ids: np.ndarray) -> None:
        if self.n:
            self._load(ids)

    @ti.kernel
    def _track(self):
        for b in range(self.com.shape[0]):
            self.track_soft(b)

    def state(self) -> dict:
        """Per env and body: ``position`` (centre of mass, m), ``rotation`` (matrix),
        ``velocity`` (m/s), ``angular_velocity`` (rad/s; one component in 2D), ``mass``."""
        if any(not s.rigid for s in self.specs):
            self._track()
        n = self.n
        out = {
            "position": self.com.to_numpy()[:, :n],
            "rotation": self.rotation.to_numpy()[:, :n],
            "velocity": self.velocity.to_numpy()[:, :n],
            "angular_velocity": self.omega.to_numpy()[:, :n],
            "mass": self.mass.to_numpy()[:, :n],
        }
        if self.dim == 2:
            rot = out["rotation"]
            out["angle"] = np.arctan2(rot[..., 1, 0], rot[..., 0, 0])
        return out
