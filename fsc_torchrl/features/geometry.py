"""Shape and boundary mask of an env's ``fluid_velocity`` field, from the scene geometry alone.

The observation grid has ``sample_res`` nodes per axis at cell centres ``(i + 0.5) h``
(:mod:`fsc_torchrl.sim.sampling`); particles are splatted with a quadratic B-spline, whose
support is ``SPLAT_SUPPORT`` cells either side of a particle. The solver holds particles in the
domain's hold box ``[hold_lo, hold_hi]`` (one cell beyond the tank walls), so a node farther than
the support from that box receives no fluid: that band outside the tank walls is the boundary,
and the mask is True on the nodes that can hold fluid.

On collected data fluid never reaches the boundary; only the particles of a rigid ball pressed
against a domain wall occasionally do (the rigid projection can place them slightly beyond the
hold box; counts: docs/design/measurements.md). The mask deliberately ignores those cells, so the features do not
depend on that artefact; :func:`fsc_torchrl.features.collection.collect_fields` counts such frames.
"""

import functools
from typing import Sequence, Tuple

import numpy as np

SPLAT_SUPPORT = 1.5  #: cells: radius of the quadratic B-spline the sampler splats with


def boundary_mask(domain, sample_res: Sequence[int] = None) -> np.ndarray:
    """Boolean ``[*sample_res]`` (default: the simulation grid), axes x, y(, z): True where a
    particle held inside ``domain`` can splat velocity; False on the always-empty boundary."""
    res = tuple(int(r) for r in (sample_res if sample_res is not None else domain.res))
    if len(res) != domain.dim:
        raise ValueError(f"sample_res must have {domain.dim} entries, got {sample_res!r}")
    axes = []
    for a, n in enumerate(res):
        h = domain.size[a] / n
        centres = (np.arange(n) + 0.5) * h
        reach = SPLAT_SUPPORT * h
        # strict: the B-spline weight is exactly 0 at the edge of its support
        axes.append((centres + reach > domain.hold_lo[a]) & (centres - reach < domain.hold_hi[a]))
    # outer "and" of the per-axis masks: axis a broadcast along the others
    return functools.reduce(np.logical_and, [m.reshape([-1 if b == a else 1 for b in range(len(axes))])
                                             for a, m in enumerate(axes)])


def env_field_geometry(env_name: str, quality: str) -> Tuple[Tuple[int, ...], np.ndarray]:
    """``(field_shape, mask)`` of env ``env_name`` at ``quality``: ``(dim, *grid)`` and the
    boundary mask ``[*grid]``, without building a simulator (no Taichi)."""
    from ..envs import field_shape, make_task

    task = make_task(env_name, quality=quality)
    layout, _ = task.build_scene(np.random.default_rng(0))
    shape = field_shape(task, layout)
    return shape, boundary_mask(layout.domain, shape[1:])
