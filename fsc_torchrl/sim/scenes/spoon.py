"""The authors' U-shaped spoon of the scoop scene: its geometry and its particles."""

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import lattice

@dataclass(frozen=True)
class SpoonGeometry:
    """The authors' U-shaped spoon, in its own frame (x right, y up), origin at the spoon
    centre (its pivot): the free end of the handle, on its top edge.

    ::

        origin
          +---- handle ----+--+             +--+   y = 0
          +----------------+  |   cavity    |  |   y = -thickness
                           |  |  (width x   |  |
                           |  |   depth)    |  |
                           |  +-------------+  |   y = -depth
                           +-------------------+   y = -depth - thickness
          x = 0      handle_length

    The handle (``handle_length`` x ``thickness``) runs along +x from the origin; the left wall
    hangs from its far end; the cavity between the two walls is ``cavity_width`` wide and
    ``cavity_depth`` deep (open at y = 0) and the bottom closes it. All lengths in m.
    """

    handle_length: float = 0.096
    cavity_width: float = 0.128
    cavity_depth: float = 0.16
    thickness: float = 0.012

    def __post_init__(self):
        for name in ("handle_length", "cavity_width", "cavity_depth", "thickness"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"SpoonGeometry.{name} must be positive, got {v!r}")

    def rectangles(self) -> list:
        """The four non-overlapping ``(lo, hi)`` rectangles (m, spoon frame): handle, left
        wall, bottom, right wall."""
        L, W, D, t = self.handle_length, self.cavity_width, self.cavity_depth, self.thickness
        return [
            ((0.0, -t), (L, 0.0)),  # handle
            ((L, -(D + t)), (L + t, 0.0)),  # left wall
            ((L + t, -(D + t)), (L + t + W, -D)),  # bottom
            ((L + t + W, -(D + t)), (L + 2 * t + W, 0.0)),  # right wall
        ]

    @property
    def area(self) -> float:
        """m^2"""
        return sum((hi[0] - lo[0]) * (hi[1] - lo[1]) for lo, hi in self.rectangles())

    @property
    def cavity(self) -> tuple:
        """``(lo, hi)`` of the cavity (m, spoon frame)."""
        L, W, D, t = self.handle_length, self.cavity_width, self.cavity_depth, self.thickness
        return (L + t, -D), (L + t + W, 0.0)

    def points(self, n_particles: int) -> np.ndarray:
        return spoon_points(n_particles, self.handle_length, self.cavity_width, self.cavity_depth, self.thickness)


def spoon_points(n_particles: int = 1536, handle_length: float = 0.096, cavity_width: float = 0.128,
                 cavity_depth: float = 0.16, thickness: float = 0.012) -> np.ndarray:
    """Rest points ``[n, 2]`` (m) of the U-shaped spoon of :class:`SpoonGeometry`, in the spoon's
    frame (origin at the spoon centre: the handle's free end, top edge; cavity opening up).

    Each of the four pieces (handle, walls, bottom) is a regular lattice with the same number of
    layers across the wall thickness and nearly square cells, sized so that the total count is
    close to ``n_particles`` (within a few particles for the default shape). The
    volume-consistent spacing of the result is ``sqrt(SpoonGeometry(...).area / n)``.
    """
    geom = SpoonGeometry(handle_length, cavity_width, cavity_depth, thickness)
    if int(n_particles) != n_particles or n_particles < 4:
        raise ValueError(f"n_particles must be an integer >= 4, got {n_particles!r}")
    s = math.sqrt(geom.area / n_particles)
    layers = max(int(round(thickness / s)), 1)
    rects = geom.rectangles()
    # length of each piece along its long axis (the other axis is the wall thickness)
    lengths = [max(hi[0] - lo[0], hi[1] - lo[1]) for lo, hi in rects]
    along = sum(lengths) * layers / n_particles  # spacing along the pieces
    pts = []
    for (lo, hi), length in zip(rects, lengths):
        n_along = max(int(round(length / along)), 1)
        horizontal = (hi[0] - lo[0]) >= (hi[1] - lo[1])
        counts = (n_along, layers) if horizontal else (layers, n_along)
        pts.append(lattice(lo, hi, counts))
    return np.concatenate(pts)


# ---------------------------------------------------------------------------------------------
# scene specs
# ---------------------------------------------------------------------------------------------

