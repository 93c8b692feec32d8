"""The fluid velocity field sampled onto a fixed observation grid.

The observation grid is independent of the simulation grid: ``sample_res`` nodes per axis at
the centres of a uniform partition of the domain. Fluid and solid particles (not drivers) are
splatted onto it with the same quadratic B-spline and APIC velocity as the simulation, and
the mass-weighted velocity is reported (0 where there is no material). The result is laid out
channels first, axes in x, y(, z) order: ``out[b, c, i, j(, k)]`` is velocity component ``c``
at node ``(i, j(, k))``.
"""


from typing import Optional, Sequence

import numpy as np
import taichi as ti

from .materials import Material
from .scene import SceneLayout
from .stencil import quadratic_stencil, scatter_add, stencil_offsets, stencil_weight

MASS_EPS = 1e-12  # kg: below this a sample node counts as empty


@ti.data_oriented
class VelocitySampler:
    def __init__(self, layout: SceneLayout, num_envs: int, particles, sample_res: Optional[Sequence[int]] = None,
                 env_stride: int = 1):
        dom = layout.domain
        self.dim = d = dom.dim
        self.res = tuple(int(r) for r in (sample_res if sample_res is not None else dom.res))
        if len(self.res) != d or min(self.res) < 1:
            raise ValueError(f"sample_res must have {d} positive entries, got {sample_res!r}")
        self.h = tuple(s / r for s, r in zip(dom.size, self.res))  # m per sample cell
        self.num_envs = num_envs
        self.env_stride = env_stride
        self.p = particles
        self.capacity = layout.capacity
        self.mom = ti.Vector.field(d, ti.f32, shape=(num_envs,) + self.res)
        self.mass = ti.field(ti.f32, shape=(num_envs,) + self.res)

    @ti.func
    def _splat(self, b, p, atomic: ti.template()):
        # node i sits at (i + 0.5) h: shift by half a cell into node coordinates
        xp = ti.Vector([self.p.x[b, p][a] / self.h[a] - 0.5 for a in ti.static(range(self.dim))])
        base, fx, w = quadratic_stencil(xp)
        m = self.p.mass[b, p]
        v = self.p.v[b, p]
        c = self.p.C[b, p]
        for off in ti.static(stencil_offsets(self.dim)):
            idx = base + off
            inside = 1
            for a in ti.static(range(self.dim)):
                if idx[a] < 0 or idx[a] >= self.res[a]:
                    inside = 0
            if inside:
                weight = stencil_weight(w, off)
                dpos = ti.Vector([(off[a] - fx[a]) * self.h[a] for a in ti.static(range(self.dim))])  # m
                mom = weight * m * (v + c @ dpos)
                scatter_add(self.mom, b, idx, mom, atomic)
                scatter_add(self.mass, b, idx, weight * m, atomic)

    @ti.func
    def _write(self, b, node, out: ti.template()):
        m = self.mass[b, node]
        v = ti.Vector.zero(ti.f32, self.dim)
        if m > MASS_EPS:
            v = self.mom[b, node] / m
        for c in ti.static(range(self.dim)):
            if ti.static(self.dim == 2):
                out[b, c, node[0], node[1]] = v[c]
            else:
                out[b, c, node[0], node[1], node[2]] = v[c]

    @ti.kernel
    def _sample_env_parallel(self, out: ti.types.ndarray(dtype=ti.f32)):
        ti.loop_config(block_dim=1)
        for i in range(self.num_envs * self.env_stride):  # see solver.env_loop_stride
            if i % self.env_stride == 0:
                b = i // self.env_stride
                for node in ti.grouped(ti.ndrange(*self.res)):
                    self.mom[b, node] = ti.Vector.zero(ti.f32, self.dim)
                    self.mass[b, node] = 0.0
                for p in range(self.capacity):
                    if self.p.active[b, p] and self.p.mat[b, p] != int(Material.DRIVER):
                        self._splat(b, p, False)
                for node in ti.grouped(ti.ndrange(*self.res)):
                    self._write(b, node, out)

    @ti.kernel
    def _clear(self):
        for I in ti.grouped(self.mass):
            self.mom[I] = ti.Vector.zero(ti.f32, self.dim)
            self.mass[I] = 0.0

    @ti.kernel
    def _splat_all(self):
        for b, p in ti.ndrange(self.num_envs, self.capacity):
            if self.p.active[b, p] and self.p.mat[b, p] != int(Material.DRIVER):
                self._splat(b, p, True)

    @ti.kernel
    def _write_all(self, out: ti.types.ndarray(dtype=ti.f32)):
        for I in ti.grouped(self.mass):
            self._write(I[0], ti.Vector([I[a + 1] for a in ti.static(range(self.dim))]), out)

    @property
    def shape(self) -> tuple:
        return (self.num_envs, self.dim) + self.res

    def sample(self, env_parallel: bool, out=None):
        if out is None:
            out = np.zeros(self.shape, dtype=np.float32)
        elif tuple(out.shape) != self.shape:
            raise ValueError(f"velocity field output must have shape {self.shape}, got {tuple(out.shape)}")
        if env_parallel:
            self._sample_env_parallel(out)
        else:
            self._clear()
            self._splat_all()
            self._write_all(out)
        return out
