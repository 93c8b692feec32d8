"""RGB frames of every env: particles coloured by material and body.

2D frames show the domain with y up. 3D frames are an orthographic front view (looking along
-z, x to the right, y up) with a depth test, fluid shaded by depth.
"""


import numpy as np
import taichi as ti

from .materials import Material
from .scene import SceneLayout

BACKGROUND = (245, 245, 240)
FLUID_COLOR = (60, 120, 215)
ELASTIC_COLOR = (235, 140, 45)
DRIVER_COLOR = (235, 190, 30)  # the paper draws fluid drivers in yellow
WALL_COLOR = (110, 110, 110)
COLLIDER_COLOR = (170, 170, 170)
BODY_PALETTE = ((205, 50, 50), (40, 160, 70), (140, 70, 180), (230, 120, 160), (40, 170, 170), (120, 90, 50),
                (90, 90, 200), (200, 160, 40))


@ti.data_oriented
class Renderer:
    def __init__(self, layout: SceneLayout, num_envs: int, particles, walls):
        self.layout = layout
        self.dim = layout.dim
        self.size = layout.domain.size
        self.num_envs = num_envs
        self.p = particles
        self.walls = walls
        self.capacity = layout.capacity
        self.body_offsets = layout.body_offsets
        self.body_counts = [b.n_particles for b in layout.bodies]
        self._frames = {}  # width -> (image field, depth field)
        nb = max(len(layout.bodies), 1)
        self.body_color = ti.Vector.field(3, ti.i32, shape=nb)
        self.body_color.from_numpy(np.array([BODY_PALETTE[i % len(BODY_PALETTE)] for i in range(nb)], dtype=np.int32))

    def _fields(self, width: int):
        if width not in self._frames:
            height = max(1, int(round(width * self.size[1] / self.size[0])))
            img = ti.Vector.field(3, ti.u8, shape=(self.num_envs, height, width))
            depth = ti.field(ti.f32, shape=(self.num_envs, height, width))
            self._frames[width] = (img, depth)
        return self._frames[width]

    @ti.func
    def _pixel(self, x, height: ti.i32, width: ti.i32):
        col = ti.cast(x[0] / self.size[0] * width, ti.i32)
        row = height - 1 - ti.cast(x[1] / self.size[1] * height, ti.i32)
        return ti.math.clamp(row, 0, height - 1), ti.math.clamp(col, 0, width - 1)

    @ti.func
    def _particle_color(self, b, p):
        mat = self.p.mat[b, p]
        color = ti.Vector(FLUID_COLOR)
        if mat == int(Material.ELASTIC):
            color = ti.Vector(ELASTIC_COLOR)
        elif mat == int(Material.DRIVER):
            color = ti.Vector(DRIVER_COLOR)
        for k in ti.static(range(len(self.body_counts))):
            if p >= self.body_offsets[k] and p < self.body_offsets[k] + self.body_counts[k]:
                if mat == int(Material.RIGID):
                    color = self.body_color[k]
        return color

    @ti.kernel
    def _draw(self, img: ti.template(), depth: ti.template(), radius: ti.i32):
        height, width = img.shape[1], img.shape[2]
        for b, r, c in img:
            img[b, r, c] = ti.Vector(BACKGROUND, dt=ti.u8)
            depth[b, r, c] = -1e30
            x = (c + 0.5) / width * self.size[0]
            y = (height - r - 0.5) / height * self.size[1]
            pos = ti.Vector.zero(ti.f32, self.dim)
            pos[0], pos[1] = x, y
            for w in ti.static(range(self.walls.n)):
                if ti.static(self.walls.params[w].axis < 2):
                    if ti.static(self.walls.params[w].side == "lower"):
                        if pos[self.walls.params[w].axis] < self.walls.position[b, w]:
                            img[b, r, c] = ti.Vector(WALL_COLOR, dt=ti.u8)
                    else:
                        if pos[self.walls.params[w].axis] > self.walls.position[b, w]:
                            img[b, r, c] = ti.Vector(WALL_COLOR, dt=ti.u8)
            for k in ti.static(range(len(self.layout.colliders))):
                lo = ti.static(self.layout.colliders[k].lo)
                hi = ti.static(self.layout.colliders[k].hi)
                if lo[0] <= x and x <= hi[0] and lo[1] <= y and y <= hi[1]:
                    img[b, r, c] = ti.Vector(COLLIDER_COLOR, dt=ti.u8)
        # fluid first, then solids and drivers on top (two passes: two offloaded loops)
        for layer in ti.static(range(2)):
            for b, p in ti.ndrange(self.num_envs, self.capacity):
                if self.p.active[b, p]:
                    is_fluid = self.p.mat[b, p] == int(Material.FLUID)
                    if (layer == 0 and is_fluid) or (layer == 1 and not is_fluid):
                        x = self.p.x[b, p]
                        row, col = self._pixel(x, height, width)
                        color = self._particle_color(b, p)
                        z = 0.0
                        if ti.static(self.dim == 3):
                            z = x[2]
                            if is_fluid:  # darker further back
                                color = ti.cast(color * (0.55 + 0.45 * z / self.size[2]), ti.i32)
                        for dr, dc in ti.ndrange((-radius, radius + 1), (-radius, radius + 1)):
                            rr, cc = row + dr, col + dc
                            if 0 <= rr < height and 0 <= cc < width:
                                if ti.static(self.dim == 3):
                                    if z + 1e-3 * layer >= depth[b, rr, cc]:
                                        depth[b, rr, cc] = z + 1e-3 * layer
                                        img[b, rr, cc] = ti.cast(color, ti.u8)
                                else:
                                    img[b, rr, cc] = ti.cast(color, ti.u8)

    def render(self, width: int) -> np.ndarray:
        if int(width) != width or width < 8:
            raise ValueError(f"render width must be an integer >= 8, got {width!r}")
        img, depth = self._fields(int(width))
        spacing = self.layout.domain.dx / 2
        radius = max(0, int(round(spacing / self.size[0] * width / 2)))
        self._draw(img, depth, radius)
        return img.to_numpy()
