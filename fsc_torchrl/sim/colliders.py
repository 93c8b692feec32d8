"""Static axis-aligned colliders that act only on chosen materials."""


import taichi as ti

from .materials import Material
from .scene import SceneLayout


@ti.data_oriented
class Colliders:
    def __init__(self, layout: SceneLayout):
        self.dim = layout.dim
        self.boxes = layout.colliders
        self.n = len(self.boxes)
        self.rigid_boxes = [c for c in self.boxes if Material.RIGID in c.materials]
        self.acts_on_rigid = bool(self.rigid_boxes)

    @ti.func
    def _nearest_face(self, box: ti.template(), x):
        """Inside ``box``: (axis, +1 for the upper face / -1 for the lower one, depth); else depth 0."""
        axis, side, depth = 0, -1, 0.0
        inside = 1
        for a in ti.static(range(self.dim)):
            if x[a] <= box.lo[a] or x[a] >= box.hi[a]:
                inside = 0
        if inside:
            depth = 1e30
            for a in ti.static(range(self.dim)):
                if x[a] - box.lo[a] < depth:
                    axis, side, depth = a, -1, x[a] - box.lo[a]
                if box.hi[a] - x[a] < depth:
                    axis, side, depth = a, 1, box.hi[a] - x[a]
        return axis, side, depth

    @ti.func
    def push_particle(self, mat, x: ti.template(), v: ti.template()):
        """Move a free particle out of every box acting on its material; no inward velocity."""
        for c in ti.static(range(self.n)):
            if (ti.static(self.boxes[c].mask) >> mat) & 1:
                axis, side, depth = self._nearest_face(self.boxes[c], x)
                if depth > 0.0:
                    for a in ti.static(range(self.dim)):
                        if axis == a:
                            if side < 0:
                                x[a] = self.boxes[c].lo[a]
                                v[a] = ti.min(v[a], 0.0)
                            else:
                                x[a] = self.boxes[c].hi[a]
                                v[a] = ti.max(v[a], 0.0)

    @ti.func
    def rigid_penetration(self, x, push_lo: ti.template(), push_hi: ti.template()):
        """Accumulate, per axis, the deepest push a rigid particle at ``x`` needs towards the
        lower (``push_lo``) and upper (``push_hi``) faces of the boxes acting on rigid bodies."""
        for c in ti.static(range(len(self.rigid_boxes))):
            axis, side, depth = self._nearest_face(self.rigid_boxes[c], x)
            if depth > 0.0:
                for a in ti.static(range(self.dim)):
                    if axis == a:
                        if side < 0:
                            push_lo[a] = ti.max(push_lo[a], depth)
                        else:
                            push_hi[a] = ti.max(push_hi[a], depth)
