"""The domain's faces (slip, sticky or open; :class:`~.config.Face`) acting on grid nodes and particles.

Grid nodes within ``boundary_cells`` of a face get its condition (with the moving walls and the
optional speed clamp); particles are held at most one cell beyond the wall plane, a safety net
that keeps every stencil inside the grid, and fluid crossing an open face is removed.
"""


import taichi as ti

from .config import Face
from .materials import Material
from .scene import SceneLayout


@ti.data_oriented
class DomainBoundary:
    def __init__(self, layout: SceneLayout, walls, max_grid_speed=None):
        dom = layout.domain
        self.dim, self.res, self.dx = dom.dim, dom.res, dom.dx
        self.bound = dom.boundary_cells
        self.faces = [Face.parse(f) for f in dom.boundary]  # x_lo, x_hi, y_lo, ...
        self.face_limits = list(zip(dom.hold_lo, dom.hold_hi))  # m, per axis: where particles are held
        self.walls = walls
        self.max_grid_speed = max_grid_speed
        self.clamp_grid = max_grid_speed is not None

    @ti.func
    def constrain_node(self, b, node, v):
        """Domain faces, moving walls and the optional speed clamp on a node velocity."""
        for a in ti.static(range(self.dim)):
            lo_face = ti.static(self.faces[2 * a])
            hi_face = ti.static(self.faces[2 * a + 1])
            if node[a] <= self.bound:
                if ti.static(lo_face == int(Face.SLIP)):
                    v[a] = ti.max(v[a], 0.0)
                elif ti.static(lo_face == int(Face.STICKY)):
                    v = ti.Vector.zero(ti.f32, self.dim)
            if node[a] >= self.res[a] - self.bound:
                if ti.static(hi_face == int(Face.SLIP)):
                    v[a] = ti.min(v[a], 0.0)
                elif ti.static(hi_face == int(Face.STICKY)):
                    v = ti.Vector.zero(ti.f32, self.dim)
        self.walls.constrain(b, ti.cast(node, ti.f32) * self.dx, v)
        if ti.static(self.clamp_grid):
            v = ti.math.clamp(v, -self.max_grid_speed, self.max_grid_speed)
        return v

    @ti.func
    def hold_particle(self, mat, x: ti.template(), v: ti.template()):
        """Hold a particle inside the faces (no outward velocity; none at all on a sticky face).
        Returns 0 if it is fluid that left through an open face (to be removed), else 1."""
        keep = 1
        for a in ti.static(range(self.dim)):
            for side in ti.static(range(2)):
                face = ti.static(self.faces[2 * a + side])
                limit = ti.static(self.face_limits[a][side])
                outside = 0
                if ti.static(side == 0):
                    outside = x[a] < limit
                else:
                    outside = x[a] > limit
                if outside:
                    if ti.static(face == int(Face.OPEN)):
                        if mat == int(Material.FLUID):
                            keep = 0
                    x[a] = limit
                    if ti.static(face == int(Face.STICKY)):
                        v = ti.Vector.zero(ti.f32, self.dim)
                    elif ti.static(side == 0):
                        v[a] = ti.max(v[a], 0.0)
                    else:
                        v[a] = ti.min(v[a], 0.0)
        return keep
