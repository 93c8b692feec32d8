"""Rigid bodies kept rigid by shape matching (Mueller et al. 2005), momentum-conserving.

After every grid-to-particle transfer, each rigid body's particles are projected onto the best
rigid motion of the body:

- centre of mass ``c = sum m x / M`` and velocity ``V = sum m v / M``;
- rotation ``R = polar(sum m (x - c) q^T)``, with rest offsets ``q`` from the body's centre of
  mass at reset (closed form in 2D; in 3D Mueller et al.'s 2016 iteration warm-started from the
  previous rotation, on the matrix divided by ``sum m |q|^2`` so its entries are of order one);
- angular velocity ``omega = I^-1 L`` with the angular momentum ``L = sum m (x - c) x v`` and
  the rotated rest inertia ``I = R I_0 R^T``;
- particles get ``x = c + R q``, ``v = V + omega x R q`` and the rigid velocity gradient as
  APIC matrix.

So linear and angular momentum of each body are preserved by the projection and no elastic
stress can build up (the authors' code projects positions only).

Rigid particles carry no elastic stress but do answer volume change with the fluid's pressure
(their J follows the grid's velocity divergence before the projection): fluid pushing into a
body compresses its particles, whose pressure pushes it back out. Without this, fluid seeps
into shape-matched bodies through the shared grid nodes and floating drafts come out too deep;
with it none does and drafts agree with Archimedes (``recipes/validate_physics.py
case=flotation``; figures: docs/design/measurements.md). Bodies that a material-aware
collider touches are then moved out of it as a whole and lose their inward velocity.
Soft (elastic) bodies are only tracked: the same statistics, no projection.
"""


import numpy as np
import taichi as ti

from .drivers import rotate_offset_velocity, skew_velocity_gradient
from .rotations import extract_rotation_3d, polar_rotation
from .scene import SceneLayout, angular_dim


ROTATION_ITERATIONS = 8  # 3D rotation refinement steps per substep (warm-started)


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
        # particle ranges as fields, so the body loop is a runtime loop: one copy of the
        # (large, in 3D) SVD code in a kernel instead of one per body
        nb = max(self.n, 1)
        self.start = ti.field(ti.i32, shape=nb)
        self.stop = ti.field(ti.i32, shape=nb)
        self.rigid = ti.field(ti.i32, shape=nb)
        if self.n:
            self.start.from_numpy(np.array(self.offsets, dtype=np.int32))
            self.stop.from_numpy(np.array([o + s.n_particles for o, s in zip(self.offsets, self.specs)], dtype=np.int32))
            self.rigid.from_numpy(np.array([int(s.rigid) for s in self.specs], dtype=np.int32))
        self.any_rigid = any(s.rigid for s in self.specs)
        self.any_soft = any(not s.rigid for s in self.specs)

    @ti.func
    def _fit(self, b, k):
        """Best rigid motion (c, V, R, omega) of body ``k``'s current particles."""
        start, stop = self.start[k], self.stop[k]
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
        rot = ti.Matrix.identity(ti.f32, self.dim)
        if ti.static(self.dim == 2):
            rot = polar_rotation(a_pq)
        else:
            rot = extract_rotation_3d(a_pq / self.scale[b, k], self.rotation[b, k], ROTATION_ITERATIONS)
        omega = ti.Vector.zero(ti.f32, self.adim)
        if ti.static(self.dim == 2):
            omega = self.inertia_inv[b, k] @ ang
        else:
            omega = rot @ self.inertia_inv[b, k] @ rot.transpose() @ ang
        return c, vel, rot, omega

    @ti.func
    def _store(self, b, k, c, vel, rot, omega):
        self.com[b, k] = c
        self.velocity[b, k] = vel
        self.rotation[b, k] = rot
        self.omega[b, k] = omega

    @ti.func
    def project(self, b, k):
        start, stop = self.start[k], self.stop[k]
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
        if ti.static(self.any_rigid):
            for k in range(self.n):
                if self.rigid[k]:
                    self.project(b, k)

    @ti.func
    def track_soft(self, b):
        if ti.static(self.any_soft):
            for k in range(self.n):
                if not self.rigid[k]:
                    c, vel, rot, omega = self._fit(b, k)
                    self._store(b, k, c, vel, rot, omega)

    @ti.func
    def init_body(self, b, k):
        """Rest shape = the loaded positions relative to their centre of mass (R = I)."""
        start, stop = self.start[k], self.stop[k]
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
            for k in range(self.n):
                self.init_body(ids[e], k)
                if self.rigid[k]:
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
        if self.any_soft:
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
