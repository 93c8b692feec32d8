"""The quadratic B-spline stencil that moves quantities between particles and grid nodes.

A particle at ``xp`` (in node units: position / node spacing) touches the ``3^dim`` nodes
``base + off``, ``off`` in ``{0, 1, 2}^dim``; ``fx = xp - base`` lies in ``[0.5, 1.5)`` on every
axis and the node's weight is the product over axes of ``w[off[a]][a]``. The solver and the
observation sampler both use it, so they splat with the same kernel.
"""


import taichi as ti

#: APIC's ``D^-1`` for quadratic B-splines (``D = dx^2 / 4 I``), in units of ``1 / dx^2``. With
#: offsets measured in cells, the affine velocity is ``C = 4 / dx * sum_i w_i v_i (off_i - fx)``,
#: and a particle's stress enters P2G as ``-dt * 4 / dx^2 * V * tau``.
APIC_D_INV_CELLS = 4.0


@ti.func
def _stencil_from_base(xp, base):
    fx = xp - ti.cast(base, ti.f32)
    w = [0.5 * (1.5 - fx) ** 2, 0.75 - (fx - 1.0) ** 2, 0.5 * (fx - 0.5) ** 2]
    return base, fx, w


@ti.func
def quadratic_stencil(xp):
    """``(base, fx, w)`` of a position ``xp`` in node units: the stencil's lowest node, the
    offset of ``xp`` from it, and the three per-axis weights ``w[0..2]`` (vectors over axes)."""
    return _stencil_from_base(xp, ti.cast(ti.floor(xp - 0.5), ti.i32))


@ti.func
def interior_quadratic_stencil(xp):
    """:func:`quadratic_stencil` for ``xp >= 0.5`` on every axis (the solver's particles, held
    at least two cells inside the grid), where truncation equals ``floor`` and is one
    instruction cheaper. (Under fast math the two also round ``fx`` differently.)"""
    return _stencil_from_base(xp, ti.cast(xp - 0.5, ti.i32))


def stencil_offsets(dim: int):
    """The ``3^dim`` node offsets of the stencil; iterate with ``for off in ti.static(...)``."""
    return ti.grouped(ti.ndrange(*([3] * dim)))


@ti.func
def stencil_weight(w: ti.template(), off: ti.template()):
    """Weight of the node at offset ``off`` (a static offset from :func:`stencil_offsets`)."""
    weight = 1.0
    for a in ti.static(range(off.n)):
        weight *= w[off[a]][a]
    return weight


@ti.func
def scatter_add(field: ti.template(), b, idx, value, atomic: ti.template()):
    """``field[b, idx] += value``: atomic when threads share nodes, plain when one thread owns the env."""
    if ti.static(atomic):
        ti.atomic_add(field[b, idx], value)
    else:
        field[b, idx] = field[b, idx] + value
