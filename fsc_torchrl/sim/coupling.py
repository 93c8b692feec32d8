"""How rigid bodies and the fluid share the grid (``SolverConfig.rigid_coupling``).

Each coupling owns the grid fields it needs beyond the solver's ``gv`` / ``gm`` (the fluid's,
or in ``shared`` everything's, momentum and then velocity, and mass) and gives the solver's
kernels four Taichi functions with the same signatures, so the kernels call them without
branches (Taichi resolves the Python object when it compiles):

``clear_node(b, node)``
    zero the coupling's own fields at a node before P2G;
``scatter(b, p, mat, v, m, c, base, fx, w, stress, atomic)``
    P2G: particle ``p``'s (material ``mat``, velocity ``v``, mass ``m``, APIC matrix ``c``) mass,
    momentum and stress impulse to its stencil's nodes;
``update_node(b, node, g)``
    the grid update: momentum to velocity, gravity ``g`` (velocity change per substep), faces;
``gather(b, mat, base, fx, w)``
    G2P: ``(v, C, divergence)`` a particle of material ``mat`` reads from its stencil.

See the solver's module docstring for what ``shared`` and ``two_phase`` do physically.
"""


import taichi as ti

from .materials import Material
from .stencil import scatter_add, stencil_offsets, stencil_weight


@ti.data_oriented
class SharedCoupling:
    """Plain MPM: one velocity field ``gv`` for fluid, solids, bodies and drivers."""

    name = "shared"
    bodies_scatter_first = False  # no particle reads another's scatter
    scratch_fields = ()  # its grid is the solver's

    def __init__(self, gv, gm, particles, boundary, dx: float, affine_scale: float):
        self.gv, self.gm, self.p, self.boundary = gv, gm, particles, boundary
        self.dim = len(gm.shape) - 1  # gm is [num_envs, *res]
        self.dx = dx
        self.affine_scale = affine_scale  # 1/m: APIC D^-1 dx (stencil.APIC_D_INV_CELLS / dx)

    @ti.func
    def clear_node(self, b, node):
        pass  # gv and gm are the solver's, cleared by it

    @ti.func
    def scatter(self, b, p, mat, v, m, c, base, fx, w: ti.template(), stress, atomic: ti.template()):
        # b indexes only the grid fields here, so the private_grids schedule passes a thread's
        # row of its grid copies (solver._p2g_into).
        # At node base+off a matrix A adds weight * A (off - fx) dx: weight * (A0 + A_dx off)
        a_dx = (m * c + stress) * self.dx
        q0 = m * v - a_dx @ fx
        for off in ti.static(stencil_offsets(self.dim)):
            weight = stencil_weight(w, off)
            idx = base + off
            scatter_add(self.gv, b, idx, weight * (q0 + a_dx @ off), atomic)
            scatter_add(self.gm, b, idx, weight * m, atomic)

    @ti.func
    def update_node(self, b, node, g):
        m = self.gm[b, node]
        v = ti.Vector.zero(ti.f32, self.dim)
        if m > 0.0:
            v = self.boundary.constrain_node(b, node, self.gv[b, node] / m + g)
        self.gv[b, node] = v

    @ti.func
    def gather(self, b, mat, base, fx, w: ti.template()):
        v = ti.Vector.zero(ti.f32, self.dim)
        s1 = ti.Matrix.zero(ti.f32, self.dim, self.dim)
        for off in ti.static(stencil_offsets(self.dim)):
            weight = stencil_weight(w, off)
            g = self.gv[b, base + off]
            v += weight * g
            s1 += weight * g.outer_product(ti.cast(off, ti.f32))
        c = self.affine_scale * (s1 - v.outer_product(fx))
        return v, c, c.trace()


@ti.data_oriented
class TwoPhaseCoupling:
    """Bodies carry their own momentum; fluid (with elastic solids) and bodies share one pressure.

    Body phase: ``gv_b`` (momentum, then velocity after the grid update: the same in-place
    convention as the fluid's ``gv``, as in every MPM code; the momentum is never read again),
    ``gm_b`` (mass), ``gvol_b`` (volume), ``phi_b`` (its share of the node's volume, set by
    the grid update) and ``gf_b`` (the rigid particles' stress impulse). At nodes with body
    volume the fluid phase also keeps its volume ``gvol_f`` and stress impulse ``gf_f`` apart
    (elsewhere it has the node to itself). Drivers scatter into both phases' momentum.
    """

    name = "two_phase"
    bodies_scatter_first = True  # fluid particles read gvol_b, which only bodies write

    def __init__(self, gv, gm, particles, boundary, dx: float, affine_scale: float):
        self.gv, self.gm, self.p, self.boundary = gv, gm, particles, boundary
        self.dim = d = len(gm.shape) - 1
        self.dx = dx
        self.affine_scale = affine_scale  # 1/m: APIC D^-1 dx (stencil.APIC_D_INV_CELLS / dx)
        shape = gm.shape
        self.gv_b = ti.Vector.field(d, ti.f32, shape=shape)
        self.gm_b = ti.field(ti.f32, shape=shape)
        self.gvol_b = ti.field(ti.f32, shape=shape)
        self.phi_b = ti.field(ti.f32, shape=shape)  # written at every node by update_node: no clear
        self.gf_b = ti.Vector.field(d, ti.f32, shape=shape)
        self.gvol_f = ti.field(ti.f32, shape=shape)
        self.gf_f = ti.Vector.field(d, ti.f32, shape=shape)
        #: what a new coupling holds as zeros (MPMSolver.reinitialise)
        self.scratch_fields = (self.gv_b, self.gm_b, self.gvol_b, self.phi_b, self.gf_b, self.gvol_f, self.gf_f)

    @ti.func
    def clear_node(self, b, node):
        self.gv_b[b, node] = ti.Vector.zero(ti.f32, self.dim)
        self.gf_f[b, node] = ti.Vector.zero(ti.f32, self.dim)
        self.gf_b[b, node] = ti.Vector.zero(ti.f32, self.dim)
        self.gm_b[b, node] = 0.0
        self.gvol_b[b, node] = 0.0
        self.gvol_f[b, node] = 0.0

    @ti.func
    def scatter(self, b, p, mat, v, m, c, base, fx, w: ti.template(), stress, atomic: ti.template()):
        # momentum per phase; at the bodies' nodes the stress impulse is also kept apart, for
        # the grid update to share it by volume. Bodies scatter first (lower particle indices;
        # the GPU schedule launches them first), so gvol_b is known here.
        a_dx = m * c * self.dx
        s_dx = stress * self.dx
        q0 = m * v - a_dx @ fx
        f0 = -s_dx @ fx
        vol = self.p.vol[b, p] * self.p.J[b, p]
        for off in ti.static(stencil_offsets(self.dim)):
            weight = stencil_weight(w, off)
            idx = base + off
            mom = weight * (q0 + a_dx @ off)
            imp = weight * (f0 + s_dx @ off)
            if mat == int(Material.RIGID):
                scatter_add(self.gv_b, b, idx, mom, atomic)
                scatter_add(self.gm_b, b, idx, weight * m, atomic)
                scatter_add(self.gvol_b, b, idx, weight * vol, atomic)
                scatter_add(self.gf_b, b, idx, imp, atomic)
            else:
                scatter_add(self.gm, b, idx, weight * m, atomic)
                if mat == int(Material.DRIVER):  # kinematic: pushes bodies as well as fluid
                    scatter_add(self.gv, b, idx, mom, atomic)
                    scatter_add(self.gv_b, b, idx, mom, atomic)
                    scatter_add(self.gm_b, b, idx, weight * m, atomic)
                else:
                    scatter_add(self.gv, b, idx, mom + imp, atomic)
                    if self.gvol_b[b, idx] > 0.0:
                        scatter_add(self.gvol_f, b, idx, weight * vol, atomic)
                        scatter_add(self.gf_f, b, idx, imp, atomic)

    @ti.func
    def update_node(self, b, node, g):
        m = self.gm[b, node]
        v = ti.Vector.zero(ti.f32, self.dim)
        vol, vol_b = self.gvol_f[b, node], self.gvol_b[b, node]
        phi = 0.0  # the body phase's share of the node's volume and of its stress force
        if vol_b > 0.0:
            phi = vol_b / (vol + vol_b)
        # gv holds the fluid phase's own stress impulse f_f (kept in gf_f too where phi > 0);
        # the node's force f_f + f_b goes (1 - phi) to the fluid, phi to the bodies
        f_f, f_b = self.gf_f[b, node], self.gf_b[b, node]
        if m > 0.0:
            v = self.boundary.constrain_node(b, node, (self.gv[b, node] - phi * f_f + (1.0 - phi) * f_b) / m + g)
        f = f_f + f_b
        m_b = self.gm_b[b, node]
        u = ti.Vector.zero(ti.f32, self.dim)
        if m_b > 0.0:
            u = self.boundary.constrain_node(b, node, (self.gv_b[b, node] + phi * f) / m_b + g)
        self.gv_b[b, node] = u
        self.phi_b[b, node] = phi
        self.gv[b, node] = v

    @ti.func
    def gather(self, b, mat, base, fx, w: ti.template()):
        """Rigid particles read the body phase's velocity, the others the fluid's; ``J`` of both
        follows the divergence of the volume-weighted mixture velocity."""
        v = ti.Vector.zero(ti.f32, self.dim)
        s1 = ti.Matrix.zero(ti.f32, self.dim, self.dim)
        v_mix = ti.Vector.zero(ti.f32, self.dim)
        s1_mix = ti.Matrix.zero(ti.f32, self.dim, self.dim)
        for off in ti.static(stencil_offsets(self.dim)):
            weight = stencil_weight(w, off)
            g = self.gv[b, base + off]
            phi = self.phi_b[b, base + off]
            g_mix = g
            if phi > 0.0:  # a body's node (rigid particles' nodes all are)
                g_b = self.gv_b[b, base + off]
                g_mix = g + phi * (g_b - g)
                if mat == int(Material.RIGID):
                    g = g_b
            v_mix += weight * g_mix
            s1_mix += weight * g_mix.outer_product(ti.cast(off, ti.f32))
            v += weight * g
            s1 += weight * g.outer_product(ti.cast(off, ti.f32))
        c = self.affine_scale * (s1 - v.outer_product(fx))
        divergence = self.affine_scale * (s1_mix.trace() - v_mix.dot(fx))
        return v, c, divergence


COUPLINGS = {c.name: c for c in (SharedCoupling, TwoPhaseCoupling)}
