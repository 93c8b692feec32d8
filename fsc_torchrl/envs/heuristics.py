"""Scripted baseline policies, one per task family.

A heuristic is a TorchRL-style policy: called on a TensorDict it writes ``"action"``. It reads
the env it was built for (its task geometry and each env's episode step), so it is a baseline
for comparison and a smoke test of the physics, not a learned controller.
"""

import numpy as np
import torch
from tensordict import TensorDictBase

from .base import FluidSolidEnv


class ScoopHeuristic:
    """Dip the spoon's cavity under a ball, then lift it slowly and upright to the goal.

    For ``dip_steps`` steps the spoon is driven (PD control on its centre) so that its cavity
    sits ``dip_depth`` below the ball nearest to the cavity; afterwards it is driven to the
    task's goal with softer gains and zero angle. Gains are in 1/s^2 and 1/s; actions are the PD accelerations divided by the
    task's acceleration scales and clipped to [-1, 1].
    """

    def __init__(self, env: FluidSolidEnv, dip_steps: int = 60, dip_depth: float = 0.1,
                 kp: float = 60.0, kd: float = 12.0, kp_angle: float = 80.0, kd_angle: float = 16.0,
                 lift_kp: float = 10.0, lift_kd: float = 6.0):
        self.env, self.task = env, env.task
        self.dip_steps, self.dip_depth = dip_steps, dip_depth
        self.kp, self.kd, self.kp_angle, self.kd_angle = kp, kd, kp_angle, kd_angle
        self.lift_kp, self.lift_kd = lift_kp, lift_kd
        lo, hi = self.task.scene.spoon.cavity
        self.cavity_offset = np.array([(lo[0] + hi[0]) / 2, lo[1]])  # cavity bottom centre, spoon frame

    def actions(self) -> np.ndarray:
        solver, scene = self.env.solver, self.task.scene
        spoon, balls = solver.driver_state(), solver.body_state()["position"]
        c, v = spoon["center"][:, 0], spoon["velocity"][:, 0]
        angle, omega = spoon["angle"][:, 0], spoon["angular_velocity"][:, 0, 0]
        # aim the cavity under the (good) ball nearest to it (the spoon pushes the others away anyway)
        cavity = c + np.einsum("bij,j->bi", spoon["rotation"][:, 0], self.cavity_offset)
        dist = np.linalg.norm(balls - cavity[:, None], axis=-1)
        bad = self.task.bad_balls
        if bad is not None:  # target variant: go for a good ball
            dist = np.where(bad, np.inf, dist)
        nearest = balls[np.arange(len(c)), np.argmin(dist, axis=1)]
        dip_target = nearest - self.cavity_offset - np.array([0.0, self.dip_depth])
        goal = np.broadcast_to(np.asarray(self.task.config.goal), c.shape)
        dipping = (self.env.steps < self.dip_steps)[:, None]
        target = np.where(dipping, dip_target, goal)
        kp, kd = np.where(dipping, self.kp, self.lift_kp), np.where(dipping, self.kd, self.lift_kd)
        accel = kp * (target - c) - kd * v
        alpha = -self.kp_angle * angle - self.kd_angle * omega
        action = np.concatenate([accel / scene.accel_scale, (alpha / scene.angular_accel_scale)[:, None]], axis=1)
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        return td.set("action", torch.as_tensor(self.actions(), device=td.device))


class SqueezeHeuristic:
    """Squeeze fast, release slowly over the net.

    Per env: while a ball that is not yet in the net floats over the net's opening, let the walls
    out at ``release_speed`` (m/s; the surface sinks and the ball drops in between the posts
    without being dragged sideways); otherwise squeeze them in at full speed (the surface rises
    over the posts and the walls push the balls towards the centre). Each wall tracks its target
    speed with a proportional acceleration that closes the error in ``response_steps`` steps.
    It ignores which balls are bad (target variant).
    """

    def __init__(self, env: FluidSolidEnv, release_speed: float = 0.25, response_steps: float = 3.0):
        self.env, self.task = env, env.task
        self.release_speed, self.response_steps = release_speed, response_steps

    def actions(self) -> np.ndarray:
        task, solver = self.task, self.env.solver
        cfg = task.config
        pos = solver.body_state()["position"]  # [B, n, 2]
        in_net = task.in_net if task.in_net is not None else np.zeros(pos.shape[:2], dtype=bool)
        (lo, _), (hi, _) = cfg.net_interior
        r = cfg.ball_radius
        over = (pos[..., 0] > lo + 0.5 * r) & (pos[..., 0] < hi - 0.5 * r) & ~in_net
        inward_target = np.where(over.any(axis=1), -self.release_speed, cfg.max_speed)  # [B], + = inward
        inward = np.array([1.0, -1.0][: cfg.n_walls])  # +x is inward for the left wall, -x for the right
        target = inward_target[:, None] * inward[None, :]
        accel = (target - solver.wall_state()["velocity"]) / (self.response_steps * solver.config.control_dt)
        return np.clip(accel / cfg.accel_scale, -1.0, 1.0).astype(np.float32).reshape(solver.num_envs, cfg.n_walls)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        return td.set("action", torch.as_tensor(self.actions(), device=td.device))


HEURISTICS = {"scoop": ScoopHeuristic, "squeeze": SqueezeHeuristic}


def make_heuristic(env: FluidSolidEnv):
    """The scripted policy of ``env``'s task family."""
    family = type(env.task).__module__.rsplit(".", 1)[-1]
    try:
        return HEURISTICS[family](env)
    except KeyError:
        raise ValueError(f"no heuristic for task family {family!r}; have: {sorted(HEURISTICS)}") from None
