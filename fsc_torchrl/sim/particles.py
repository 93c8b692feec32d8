"""Particle storage of a batch of envs: one leading env axis on every field."""


import numpy as np
import taichi as ti

from .materials import Material
from .scene import SceneLayout


@ti.data_oriented
class Particles:
    """Fields ``[num_envs, capacity]``: position ``x`` (m), velocity ``v`` (m/s), APIC affine
    velocity ``C`` (1/s), volume ratio ``J`` (fluid), deformation gradient ``F`` (only if the
    layout has an elastic material), ``mass`` (kg), rest ``vol`` (m^d), ``mat``
    (:class:`Material`), ``active`` (0/1), rest offsets ``rest`` of body and driver particles,
    and a per-env stack of free fluid slots that spouts emit into."""

    def __init__(self, layout: SceneLayout, num_envs: int):
        d, n = layout.dim, layout.capacity
        self.dim, self.num_envs, self.capacity = d, num_envs, n
        self.free_start = layout.free_start
        self.has_elastic = layout.elastic is not None
        shape = (num_envs, n)
        self.x = ti.Vector.field(d, ti.f32, shape=shape)
        self.v = ti.Vector.field(d, ti.f32, shape=shape)
        self.C = ti.Matrix.field(d, d, ti.f32, shape=shape)
        self.F = ti.Matrix.field(d, d, ti.f32, shape=shape if self.has_elastic else (1, 1))
        self.J = ti.field(ti.f32, shape=shape)
        self.mass = ti.field(ti.f32, shape=shape)
        self.vol = ti.field(ti.f32, shape=shape)
        self.mat = ti.field(ti.i32, shape=shape)
        self.active = ti.field(ti.i32, shape=shape)
        self.rest = ti.Vector.field(d, ti.f32, shape=(num_envs, max(self.free_start, 1)))
        self.free_stack = ti.field(ti.i32, shape=shape)
        self.free_top = ti.field(ti.i32, shape=num_envs)

    @ti.func
    def push_free(self, b, p, atomic: ti.template()):
        """Deactivate fluid particle ``p`` of env ``b`` and return its slot to the pool."""
        self.active[b, p] = 0
        top = 0
        if ti.static(atomic):
            top = ti.atomic_add(self.free_top[b], 1)
        else:
            top = self.free_top[b]
            self.free_top[b] = top + 1
        self.free_stack[b, top] = p

    @ti.kernel
    def _load(self, ids: ti.types.ndarray(dtype=ti.i32, ndim=1), x: ti.types.ndarray(ndim=3),
              v: ti.types.ndarray(ndim=3), mass: ti.types.ndarray(ndim=2), vol: ti.types.ndarray(ndim=2),
              mat: ti.types.ndarray(ndim=2), active: ti.types.ndarray(ndim=2)):
        for e, p in ti.ndrange(ids.shape[0], self.capacity):
            b = ids[e]
            for d in ti.static(range(self.dim)):
                self.x[b, p][d] = x[e, p, d]
                self.v[b, p][d] = v[e, p, d]
            self.C[b, p] = ti.Matrix.zero(ti.f32, self.dim, self.dim)
            if ti.static(self.has_elastic):
                self.F[b, p] = ti.Matrix.identity(ti.f32, self.dim)
            self.J[b, p] = 1.0
            self.mass[b, p] = mass[e, p]
            self.vol[b, p] = vol[e, p]
            self.mat[b, p] = mat[e, p]
            self.active[b, p] = active[e, p]
        # Rebuild each reset env's pool of free fluid slots (serial per env: deterministic order).
        for e in range(ids.shape[0]):
            b = ids[e]
            self.free_top[b] = 0
            p = self.capacity - 1
            while p >= self.free_start:
                if self.active[b, p] == 0 and self.mat[b, p] == int(Material.FLUID):
                    self.push_free(b, p, False)
                p -= 1

    def load(self, ids: np.ndarray, states) -> None:
        st = lambda name, dtype: np.ascontiguousarray(np.stack([getattr(s, name) for s in states]), dtype=dtype)
        self._load(ids, st("x", np.float32), st("v", np.float32), st("mass", np.float32),
                   st("volume", np.float32), st("material", np.int32), st("active", np.int32))

    def to_numpy(self, env=None) -> dict:
        """Copy of env ``env``'s particles, or of every env's (leading env axis) for ``None``
        (for tests, validation and plots; not a hot path). Each call copies every env from the
        device, so read all envs at once rather than one call per env."""
        out = {name: getattr(self, name).to_numpy() for name in ("x", "v", "J", "mass", "vol", "mat", "active")}
        out["active"] = out["active"].astype(bool)
        return out if env is None else {name: a[env] for name, a in out.items()}
