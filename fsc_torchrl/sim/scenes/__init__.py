"""Scene specs: the authors' 2D scoop scene (and a small one), our 2D squeeze tank, the 3D balance scene,
one module each (``spec`` holds what they share).

Each scene is a frozen dataclass *spec* whose fields are the scene's constants (units in the
field comments; the 2D scenes use the authors' non-dimensional unit-square world: lengths in
domain units "m", gravity 60 "m/s^2", 2D densities per unit area). A spec builds a layout and a
random initial state from a NumPy generator and gives the matching :class:`SolverConfig`::

    spec = get_scene("paper2d")
    layout, state, config = spec.make(np.random.default_rng(0))
    # or: layout, state, config = make_scene("paper2d", seed=0)

Every state a spec builds has the same layout (particle counts depend only on the spec, never on
the random draw), so a batched solver allocated for one state can be reset with any other.

``quality`` is a resolution factor: the grid has ``quality`` times more nodes per axis, particle
counts grow with ``quality ** dim``, the substep shrinks as ``1 / quality`` and the substeps per
control step grow as ``quality``, so a control step always covers the same simulated time and
the acoustic CFL number stays the same.

Particle sizes are *volume consistent*: a group of ``n`` particles filling a region of volume
``V`` gets ``V / n`` per particle (``spacing = (V / n) ** (1 / dim)``), so bodies and fluid have
exactly their nominal mass whatever the lattice rounding. (The authors' code gave every particle
``(dx / 2) ** 2``, which makes their balls about 2.5 times heavier than ``density * area``.)
"""

import numpy as np

from .balance import BODY_SHAPES, BalanceScene, equal_volume_shape
from .scoop import ScoopScene
from .spec import ball_points, body_points, box_counts
from .spoon import SpoonGeometry, spoon_points
from .squeeze import SqueezeScene

SCENES = {
    "paper2d": ScoopScene(quality=2.0),
    "paper3d": BalanceScene(quality=1.0),
    "small2d": ScoopScene(quality=1.0),
}


def get_scene(name: str):
    """The spec registered as ``name`` in :data:`SCENES`."""
    try:
        return SCENES[name]
    except KeyError:
        raise ValueError(f"unknown scene {name!r}; valid: {sorted(SCENES)}") from None


def make_scene(name: str, seed: int = 0, schedule: str = "auto") -> tuple:
    """``(layout, state, solver_config)`` of scene ``name`` with a random state from ``seed``."""
    return get_scene(name).make(np.random.default_rng(seed), schedule=schedule)


__all__ = ["BODY_SHAPES", "BalanceScene", "SCENES", "ScoopScene", "SpoonGeometry", "SqueezeScene", "ball_points",
           "body_points", "box_counts", "equal_volume_shape", "get_scene", "make_scene", "spoon_points"]
