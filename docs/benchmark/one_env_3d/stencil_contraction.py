"""Would contracting the quadratic stencil one axis at a time, or packing a node's momentum and
mass into one 4-vector, make P2G and G2P cheaper?

Issue 14 item 9 asks for 30 ms per control step of one full-pool paper3d env; P2G and G2P are
~90% of a step (docs/design/measurements.md). The solver loops over the ``3^dim`` stencil nodes
with the product weight ``wx*wy*wz`` at each. The same sums can be taken axis by axis: G2P sums
``w_k g`` along the last axis first, then along the others, carrying the offset-weighted sums
that make up the APIC matrix; P2G builds the momentum ``q0 + A off`` incrementally per axis.
Same math, another summation order: not bit-identical to the solver's loops (roundoff-level).
Packed P2G: the solver's loop, but each node's momentum and mass in one ``vec4`` (16 bytes, one
read-modify-write per node instead of two in two arrays); the same sums in the same order.

Standalone kernels with the solver's shapes (20 000 particles sorted by node in a 0.6 x 0.4 x 0.4 m
block of the 80x48x32 grid, 20 substeps; 2D: 7 000 particles, 128x128, 40 substeps), one thread, taking turns in one
process; prints the fastest and the median of ``--reps`` launches and the largest difference.

    python docs/benchmark/one_env_3d/stencil_contraction.py
"""

import argparse
import time

import numpy as np
import taichi as ti

from fsc_torchrl.sim.stencil import interior_quadratic_stencil as stencil, stencil_offsets, stencil_weight

ti.init(arch=ti.cpu, cpu_max_num_threads=1, offline_cache=False)


@ti.data_oriented
class Case:
    def __init__(self, dim, n, res, substeps, dx, lo, hi, seed=0):
        self.dim, self.n, self.substeps, self.inv_dx = dim, n, substeps, 1.0 / dx
        self.x = ti.Vector.field(dim, ti.f32, shape=(1, n))
        self.v = ti.Vector.field(dim, ti.f32, shape=(1, n))
        self.C = ti.Matrix.field(dim, dim, ti.f32, shape=(1, n))
        self.m = ti.field(ti.f32, shape=(1, n))
        self.gv = ti.Vector.field(dim, ti.f32, shape=(1,) + res)
        self.gm = ti.field(ti.f32, shape=(1,) + res)
        self.g4 = ti.Vector.field(dim + 1, ti.f32, shape=(1,) + res)  # momentum and mass, packed
        rng = np.random.default_rng(seed)
        # a block of fluid in [lo, hi] (metres), at least two cells inside the grid on every side
        assert all(2 <= l * self.inv_dx and h * self.inv_dx <= r - 3 for l, h, r in zip(lo, hi, res))
        pos = rng.uniform(lo, hi, size=(n, dim)).astype(np.float32)
        pos = pos[np.lexsort(pos.T[::-1])]  # sorted by cell, as the solver's fluid sort leaves them
        self.x.from_numpy(pos[None])
        self.v.from_numpy(rng.normal(size=(1, n, dim)).astype(np.float32))
        self.C.from_numpy(rng.normal(size=(1, n, dim, dim)).astype(np.float32))
        self.m.fill(0.3)
        self.gv_init = rng.normal(size=(1,) + res + (dim,)).astype(np.float32)

    @ti.kernel
    def g2p_nodes(self):
        ti.loop_config(serialize=True)
        for _ in range(1):
            for s in range(self.substeps):
                for p in range(self.n):
                    base, fx, w = stencil(self.x[0, p] * self.inv_dx)
                    vv = ti.Vector.zero(ti.f32, self.dim)
                    s1 = ti.Matrix.zero(ti.f32, self.dim, self.dim)
                    for off in ti.static(stencil_offsets(self.dim)):  # the solver's loop
                        wt = stencil_weight(w, off)
                        g = self.gv[0, base + off]
                        vv += wt * g
                        s1 += wt * g.outer_product(ti.cast(off, ti.f32))
                    self.v[0, p] = vv
                    self.C[0, p] = s1 - vv.outer_product(fx)

    @ti.kernel
    def g2p_axes(self):
        ti.loop_config(serialize=True)
        for _ in range(1):
            for s in range(self.substeps):
                for p in range(self.n):
                    base, fx, w = stencil(self.x[0, p] * self.inv_dx)
                    z = ti.Vector.zero(ti.f32, self.dim)
                    vv, sx, sy, sz = z, z, z, z
                    for i in ti.static(range(3)):
                        vi, vyi, vzi = z, z, z
                        if ti.static(self.dim == 2):
                            for j in ti.static(range(3)):
                                g = self.gv[0, base + ti.Vector([i, j])]
                                vi += w[j][1] * g
                                if ti.static(j > 0):
                                    vyi += (w[j][1] * j) * g
                        else:
                            for j in ti.static(range(3)):
                                t, u = z, z
                                for k in ti.static(range(3)):
                                    g = self.gv[0, base + ti.Vector([i, j, k])]
                                    t += w[k][2] * g
                                    if ti.static(k > 0):
                                        u += (w[k][2] * k) * g
                                vi += w[j][1] * t
                                if ti.static(j > 0):
                                    vyi += (w[j][1] * j) * t
                                vzi += w[j][1] * u
                        vv += w[i][0] * vi
                        if ti.static(i > 0):
                            sx += (w[i][0] * i) * vi
                        sy += w[i][0] * vyi
                        sz += w[i][0] * vzi
                    self.v[0, p] = vv
                    if ti.static(self.dim == 2):
                        self.C[0, p] = ti.Matrix.cols([sx, sy]) - vv.outer_product(fx)
                    else:
                        self.C[0, p] = ti.Matrix.cols([sx, sy, sz]) - vv.outer_product(fx)

    @ti.kernel
    def p2g_nodes(self):
        ti.loop_config(serialize=True)
        for _ in range(1):
            for s in range(self.substeps):
                for p in range(self.n):
                    base, fx, w = stencil(self.x[0, p] * self.inv_dx)
                    mp = self.m[0, p]
                    a = mp * self.C[0, p] / self.inv_dx
                    q0 = mp * self.v[0, p] - a @ fx
                    for off in ti.static(stencil_offsets(self.dim)):  # the solver's loop
                        wt = stencil_weight(w, off)
                        idx = base + off
                        self.gv[0, idx] = self.gv[0, idx] + wt * (q0 + a @ off)
                        self.gm[0, idx] = self.gm[0, idx] + wt * mp

    @ti.kernel
    def p2g_axes(self):
        ti.static_assert(self.dim == 3)
        ti.loop_config(serialize=True)
        for _ in range(1):
            for s in range(self.substeps):
                for p in range(self.n):
                    base, fx, w = stencil(self.x[0, p] * self.inv_dx)
                    mp = self.m[0, p]
                    a = mp * self.C[0, p] / self.inv_dx
                    q0 = mp * self.v[0, p] - a @ fx
                    for i in ti.static(range(3)):
                        qi = q0 + ti.Vector([a[r, 0] for r in ti.static(range(3))]) * i
                        for j in ti.static(range(3)):
                            wij = w[i][0] * w[j][1]
                            qij = qi + ti.Vector([a[r, 1] for r in ti.static(range(3))]) * j
                            for k in ti.static(range(3)):
                                wt = wij * w[k][2]
                                idx = base + ti.Vector([i, j, k])
                                self.gv[0, idx] = self.gv[0, idx] + wt * (qij + ti.Vector([a[r, 2] for r in ti.static(range(3))]) * k)
                                self.gm[0, idx] = self.gm[0, idx] + wt * mp


    @ti.kernel
    def p2g_packed(self):
        ti.loop_config(serialize=True)
        for _ in range(1):
            for s in range(self.substeps):
                for p in range(self.n):
                    base, fx, w = stencil(self.x[0, p] * self.inv_dx)
                    mp = self.m[0, p]
                    a = mp * self.C[0, p] / self.inv_dx
                    q0 = mp * self.v[0, p] - a @ fx
                    for off in ti.static(stencil_offsets(self.dim)):  # the solver's loop, one array
                        wt = stencil_weight(w, off)
                        idx = base + off
                        q = q0 + a @ off
                        if ti.static(self.dim == 2):
                            self.g4[0, idx] = self.g4[0, idx] + wt * ti.Vector([q[0], q[1], mp])
                        else:
                            self.g4[0, idx] = self.g4[0, idx] + wt * ti.Vector([q[0], q[1], q[2], mp])

    def split_grid(self):
        """(momentum, mass) of whichever P2G ran last: the packed array's if it holds any mass."""
        g4 = self.g4.to_numpy()
        if np.abs(g4[..., -1]).max() > 0:
            return g4[..., :-1], g4[..., -1]
        return self.gv.to_numpy(), self.gm.to_numpy()


def race(case, pair, reps, read):
    outputs = []
    for fn in pair:  # compile, and the result of one launch from the same grid
        case.gv.from_numpy(case.gv_init)
        case.gm.fill(0.0)
        case.g4.from_numpy(np.concatenate([case.gv_init, np.zeros_like(case.gv_init[..., :1])], axis=-1))
        fn()
        ti.sync()
        outputs.append(read())
    times = [[], []]
    for _ in range(reps):
        for k, fn in enumerate(pair):
            t0 = time.perf_counter()
            fn()
            ti.sync()
            times[k].append((time.perf_counter() - t0) * 1e3)
    diff = max(float(np.abs(a - b).max() / max(np.abs(a).max(), 1e-30)) for a, b in zip(*outputs))
    return [(min(t), float(np.median(t))) for t in times], diff


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--reps", type=int, default=7)
    args = parser.parse_args()
    # paper3d's grid (dx 0.02 m, 1.6 x 0.96 x 0.64 m) and pool; paper2d's 128^2 grid
    c3 = Case(3, 20000, (80, 48, 32), 20, dx=0.02, lo=(0.3, 0.1, 0.1), hi=(0.9, 0.5, 0.5))
    c2 = Case(2, 7000, (128, 128), 40, dx=1 / 128, lo=(0.1, 0.1), hi=(0.9, 0.5))
    runs = (("3D G2P", c3, (c3.g2p_nodes, c3.g2p_axes), lambda c=c3: (c.v.to_numpy(), c.C.to_numpy())),
            ("3D P2G", c3, (c3.p2g_nodes, c3.p2g_axes), lambda c=c3: (c.gv.to_numpy(), c.gm.to_numpy())),
            ("3D P2G packed", c3, (c3.p2g_nodes, c3.p2g_packed), c3.split_grid),
            ("2D G2P", c2, (c2.g2p_nodes, c2.g2p_axes), lambda c=c2: (c.v.to_numpy(), c.C.to_numpy())))
    for name, case, pair, read in runs:
        (nodes, axes), diff = race(case, pair, args.reps, read)
        other = "packed" if "packed" in name else "axis by axis"
        print(f"{name}: node loop {nodes[0]:.1f} ms (median {nodes[1]:.1f}), {other} {axes[0]:.1f} ms "
              f"(median {axes[1]:.1f}): {nodes[0] / axes[0]:.2f}x fastest, {nodes[1] / axes[1]:.2f}x median; "
              f"largest relative difference {diff:.1e}")


if __name__ == "__main__":
    main()
