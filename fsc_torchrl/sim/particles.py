"""Particle storage of a batch of envs: one leading env axis on every field, and the sort that
keeps a fluid pool's memory order close to its order in space."""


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
    and a per-env stack of free fluid slots that spouts emit into.

    :meth:`sort_pool` reorders an env's free range (``[free_start, capacity)``, the fluid and
    the pool) by grid cell. Particles start in lattice or emission order, neighbours in space
    next to each other in memory; sloshing, and a spout reusing the slots of fluid that left
    in whatever order it left, scatter them, and P2G and G2P then miss the cache on most
    grid nodes: one paper-quality balance env with its whole pool in flight (one thread) slowed
    from 71-76 to 82-114 ms per step within 60 steps, and ran at 62-65 ms after one sort
    (docs/benchmark/README.md)."""

    def __init__(self, layout: SceneLayout, num_envs: int, sortable: bool = False):
        d, n = layout.dim, layout.capacity
        self.dim, self.num_envs, self.capacity = d, num_envs, n
        self.res, self.inv_dx = layout.domain.res, 1.0 / layout.domain.dx
        self.n_cells = int(np.prod(self.res))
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
        if sortable:  # the sort's scratch: keys, each cell's first slot, a copy of every field
            self._sort_key = ti.field(ti.i32, shape=shape)
            self._sort_start = ti.field(ti.i32, shape=(num_envs, self.n_cells + 1))  # cells, then inactive
            self._sort_fields = [(f, _like(f)) for f in self._per_particle()]
        self.sortable = sortable
        #: the sort's scratch: zeros in new Particles (MPMSolver.reinitialise)
        self.scratch_fields = ((self._sort_key, self._sort_start, *(copy for _, copy in self._sort_fields))
                               if sortable else ())

    def _per_particle(self) -> list:
        """Every field with one entry per particle (what a sort moves)."""
        fields = [self.x, self.v, self.C, self.J, self.mass, self.vol, self.mat, self.active]
        return fields + [self.F] if self.has_elastic else fields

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
        for e in range(ids.shape[0]):
            self._rebuild_free_stack(ids[e])

    @ti.func
    def _rebuild_free_stack(self, b):
        """Env ``b``'s pool of free fluid slots, lowest index on top (serial: deterministic order)."""
        self.free_top[b] = 0
        p = self.capacity - 1
        while p >= self.free_start:
            if self.active[b, p] == 0 and self.mat[b, p] == int(Material.FLUID):
                self.push_free(b, p, False)
            p -= 1

    def sort_pool(self, ids: np.ndarray) -> None:
        """Reorder the free range of envs ``ids`` by grid cell, active particles first (a stable
        counting sort: equal cells keep their order, so the result is a function of the state)."""
        if not self.sortable:
            raise RuntimeError("these particles were allocated without sortable=True")
        if self.capacity > self.free_start and len(ids):
            self._sort(np.ascontiguousarray(ids, dtype=np.int32))

    @ti.func
    def _cell_key(self, b, p):
        key = self.n_cells  # inactive: after every cell
        if self.active[b, p]:
            cell = ti.cast(self.x[b, p] * self.inv_dx, ti.i32)
            key = 0
            for a in ti.static(range(self.dim)):
                key = key * self.res[a] + ti.min(ti.max(cell[a], 0), self.res[a] - 1)
        return key

    @ti.kernel
    def _sort(self, ids: ti.types.ndarray(dtype=ti.i32, ndim=1)):
        for e in range(ids.shape[0]):
            b = ids[e]
            for k in range(self._sort_start.shape[1]):
                self._sort_start[b, k] = 0
            for p in range(self.free_start, self.capacity):
                k = self._cell_key(b, p)
                self._sort_key[b, p] = k
                self._sort_start[b, k] += 1
            start = self.free_start  # cell counts -> each cell's first slot
            for k in range(self._sort_start.shape[1]):
                n = self._sort_start[b, k]
                self._sort_start[b, k] = start
                start += n
            for p in range(self.free_start, self.capacity):
                k = self._sort_key[b, p]
                dst = self._sort_start[b, k]
                self._sort_start[b, k] = dst + 1
                for f, tmp in ti.static(self._sort_fields):
                    tmp[b, dst] = f[b, p]
            for p in range(self.free_start, self.capacity):
                for f, tmp in ti.static(self._sort_fields):
                    f[b, p] = tmp[b, p]
            self._rebuild_free_stack(b)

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


def _like(field):
    """A field of ``field``'s kind, type and shape (the sort's scratch copy)."""
    if isinstance(field, ti.MatrixField):
        if field.ndim == 1:  # the element's dimensions: a vector
            return ti.Vector.field(field.n, field.dtype, shape=field.shape)
        return ti.Matrix.field(field.n, field.m, field.dtype, shape=field.shape)
    return ti.field(field.dtype, shape=field.shape)
