"""Moving kinematic walls (the squeeze task's side walls), commanded by acceleration."""


import numpy as np
import taichi as ti

from .scene import SceneLayout


@ti.data_oriented
class MovingWalls:
    """Per env and wall: ``position`` (m) along the wall's axis, ``velocity`` (m/s) and the
    commanded ``accel`` (m/s^2). Integrated every substep; the speed is clamped to the wall's
    ``max_speed`` and the position to its limits, where the wall stops."""

    def __init__(self, layout: SceneLayout, num_envs: int, dt: float):
        self.params = layout.walls
        # particles are held at most one cell inside the solid; the grid condition stops them
        self.hold = layout.domain.dx
        self.n = len(self.params)
        self.dt = dt
        shape = (num_envs, max(self.n, 1))
        self.position = ti.field(ti.f32, shape=shape)
        self.velocity = ti.field(ti.f32, shape=shape)
        self.accel = ti.field(ti.f32, shape=shape)

    @ti.func
    def update(self, b):
        for w in ti.static(range(self.n)):
            vel = ti.math.clamp(self.velocity[b, w] + self.dt * self.accel[b, w], -self.params[w].max_speed, self.params[w].max_speed)
            pos = self.position[b, w] + self.dt * vel
            if pos < self.params[w].limits[0]:
                pos, vel = self.params[w].limits[0], 0.0
            if pos > self.params[w].limits[1]:
                pos, vel = self.params[w].limits[1], 0.0
            self.position[b, w] = pos
            self.velocity[b, w] = vel

    @ti.func
    def constrain(self, b, x, v: ti.template()):
        """Grid node (or particle) at ``x``: no penetration into any wall's solid side; the
        normal velocity is at least the wall's (it pushes, it does not pull)."""
        for w in ti.static(range(self.n)):
            a = ti.static(self.params[w].axis)
            if ti.static(self.params[w].side == "lower"):
                if x[a] <= self.position[b, w]:
                    v[a] = ti.max(v[a], self.velocity[b, w])
            else:
                if x[a] >= self.position[b, w]:
                    v[a] = ti.min(v[a], self.velocity[b, w])

    @ti.func
    def project_particle(self, b, x: ti.template(), v: ti.template()):
        for w in ti.static(range(self.n)):
            a = ti.static(self.params[w].axis)
            if ti.static(self.params[w].side == "lower"):
                if x[a] < self.position[b, w] - self.hold:
                    x[a] = self.position[b, w] - self.hold
                    v[a] = ti.max(v[a], self.velocity[b, w])
            else:
                if x[a] > self.position[b, w] + self.hold:
                    x[a] = self.position[b, w] + self.hold
                    v[a] = ti.min(v[a], self.velocity[b, w])

    @ti.kernel
    def _load(self, ids: ti.types.ndarray(dtype=ti.i32, ndim=1), pos: ti.types.ndarray(ndim=2),
              vel: ti.types.ndarray(ndim=2)):
        for e in range(ids.shape[0]):
            for w in ti.static(range(self.n)):
                self.position[ids[e], w] = pos[e, w]
                self.velocity[ids[e], w] = vel[e, w]
                self.accel[ids[e], w] = 0.0

    def load(self, ids: np.ndarray, states) -> None:
        if self.n:
            self._load(ids, np.stack([s.wall_position for s in states]).astype(np.float32),
                       np.stack([s.wall_velocity for s in states]).astype(np.float32))

    @ti.kernel
    def _set_accel(self, accel: ti.types.ndarray(ndim=2)):
        for b, w in ti.ndrange(accel.shape[0], self.n):
            self.accel[b, w] = accel[b, w]

    def set_accel(self, accel) -> None:
        if self.n:
            self._set_accel(accel)

    def state(self) -> dict:
        return {"position": self.position.to_numpy()[:, : self.n], "velocity": self.velocity.to_numpy()[:, : self.n]}
