"""Scripted baseline policies, one per task family (and one for scoop target balls).

Each task names its own in ``heuristic_name``, a key of :data:`HEURISTICS`; :func:`make_heuristic`
looks it up.

A heuristic is a TorchRL-style policy: called on a TensorDict it writes ``"action"``. It reads
the env it was built for (its task geometry and each env's episode step), so it is a baseline
for comparison and a smoke test of the physics, not a learned controller.
"""

from typing import Optional

import numpy as np
import torch
from tensordict import TensorDictBase

from .base import FluidSolidEnv


class ScoopHeuristic:
    """Plunge the spoon to the floor under the balls, then rise straight up and hold at the goal.

    The balls behave almost like tracers of the sloshing flow (a spoon coming at a ball from the
    side pushes it away with its bow wave), so the heuristic does not chase one: it keeps the
    cavity under the mean x of the balls while it dives at ``speed`` until the spoon's bottom is
    within ``floor_gap`` of the floor, then rises at ``speed``, lifting the column of fluid above
    the cavity with the balls in it, and once at the goal's height holds the spoon at the goal
    (PD control), upright. (Scoop target balls has its own :class:`ScoopTargetHeuristic`.) Vertical speeds are tracked
    with a proportional acceleration that closes the error in ``response_steps`` steps; gains
    are in 1/s^2 and 1/s; actions are accelerations divided by the task's acceleration scales,
    clipped to [-1, 1].
    """

    def __init__(self, env: FluidSolidEnv, speed: float = 3.0, floor_gap: float = 0.03,
                 response_steps: float = 3.0, kp: float = 60.0, kd: float = 12.0,
                 kp_angle: float = 80.0, kd_angle: float = 16.0):
        self.env, self.task = env, env.task
        self.speed, self.floor_gap, self.response_steps = speed, floor_gap, response_steps
        self.kp, self.kd, self.kp_angle, self.kd_angle = kp, kd, kp_angle, kd_angle
        scene = self.task.scene
        lo, hi = scene.spoon.cavity
        self.cavity_x = 0.5 * (lo[0] + hi[0])  # cavity centre along the spoon's x (spoon frame)
        self.half_width = 0.5 * (hi[0] - lo[0])
        self.bottom = lo[1] - scene.spoon.thickness  # spoon bottom below its centre (spoon frame)
        self.floor = scene.domain.interior_lo[1]
        self._rising = np.zeros(env.num_envs, dtype=bool)  # per env: dived, now rising

    def actions(self) -> np.ndarray:
        solver, cfg = self.env.solver, self.task.config
        spoon, balls = solver.driver_state(), solver.body_state()["position"]
        c, v = spoon["center"][:, 0], spoon["velocity"][:, 0]
        angle, omega = spoon["angle"][:, 0], spoon["angular_velocity"][:, 0, 0]
        self._rising &= self.env.steps > 0  # a new episode dives again
        self._rising |= c[:, 1] + self.bottom < self.floor + self.floor_gap
        balls_x = balls[..., 0].mean(axis=1)
        goal = np.asarray(cfg.goal)
        at_goal = self._rising & (c[:, 1] >= goal[1])
        target_x = np.where(at_goal, goal[0], balls_x - self.cavity_x)
        ax = self.kp * (target_x - c[:, 0]) - self.kd * v[:, 0]
        vy = np.where(self._rising, self.speed, -self.speed)
        ay = np.where(at_goal, self.kp * (goal[1] - c[:, 1]) - self.kd * v[:, 1],
                      (vy - v[:, 1]) / (self.response_steps * solver.config.control_dt))
        return self._action(ax, ay, angle, omega)

    def _action(self, ax, ay, angle, omega) -> np.ndarray:
        """Actions ``[B, 3]`` from linear accelerations (m/s^2) and a PD hold of the spoon upright."""
        scene = self.task.scene
        alpha = -self.kp_angle * angle - self.kd_angle * omega
        action = np.stack([ax / scene.accel_scale, ay / scene.accel_scale, alpha / scene.angular_accel_scale], axis=1)
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        return td.set("action", torch.as_tensor(self.actions(), device=td.device))


class ScoopTargetHeuristic(ScoopHeuristic):
    """Scoop target balls: pick one good ball, dive beside it, slide under it and rise with it.

    The balls move almost like tracers of the fluid: a spoon coming down on a ball pushes it
    down and away with the fluid under its bottom, and plunging to the floor (the
    :class:`ScoopHeuristic`) lifts a cavity-wide column with every ball in it, mostly bad ones
    here. So the spoon goes for one good ball from below, straight from the reset (the balls
    hardly rise before the spoon is down, so waiting gains nothing):

    1. *Dive*: pick the target, the good ball with the best score (``good_weight`` per good
       ball minus ``bad_weight`` per bad ball within ``column_width`` cavity half-widths of it,
       minus ``dist_weight`` (1/m) times the spoon's horizontal travel to it; balls the cavity
       cannot reach, at the tank's side walls, are penalised by ``reach_weight`` (1/m) per metre
       out of reach), and dive at up to ``dive_speed`` (m/s) to ``side_offset`` (m, signed:
       negative is left; mirrored where there is no room) from the spoon position that centres
       the cavity under the ball, moving sideways at up to ``move_speed`` (m/s), until the
       cavity's rim is ``margin`` (m) below the ball (or the spoon is ``floor_gap`` above the
       floor).
    2. *Sweep*: slide sideways at up to ``sweep_speed`` (m/s) at that depth until the cavity is
       centred under the ball; the ball is not in the way, so it is hardly pushed.
    3. *Rise*: rise at up to ``rise_speed`` (m/s), still centring the cavity under the ball, and
       lift it with the fluid in and over the cavity.
    4. *Hold*: from the goal's height on, hold the spoon at the goal, upright. If no good ball is
       in the spoon there before step ``retry_until``, pick a target again and dive again.

    Positions are tracked with velocity targets ``pos_gain`` (1/s) times the position error,
    clipped to the phase's speed; the accelerations that reach them in ``response_steps`` steps
    are divided by the task's acceleration scales and clipped to [-1, 1].
    """

    DIVE, SWEEP, RISE, HOLD = range(4)
    PHASE_TOLERANCE = 0.01  #: m: a phase's target height counts as reached within this
    AIM_TOLERANCE = 0.015  #: m: the cavity counts as centred under the ball within this
    RISE_OVERSHOOT = 0.05  #: m: the rise aims this far above the goal, to cross it at speed
    HOLD_SPEED = 1.0  #: m/s: vertical speed limit while holding at the goal

    def __init__(self, env: FluidSolidEnv, side_offset: float = -0.1, margin: float = 0.04,
                 dive_speed: float = 3.0, move_speed: float = 2.0, sweep_speed: float = 0.5, rise_speed: float = 0.5,
                 pos_gain: float = 10.0, floor_gap: float = 0.03, column_width: float = 1.6, good_weight: float = 1.0,
                 bad_weight: float = 2.0, dist_weight: float = 3.0, reach_weight: float = 20.0,
                 retry_until: int = 110, **gains):
        super().__init__(env, floor_gap=floor_gap, **gains)
        self.side_offset, self.margin = side_offset, margin
        self.dive_speed, self.move_speed, self.sweep_speed, self.rise_speed = dive_speed, move_speed, sweep_speed, rise_speed
        self.pos_gain, self.column_width, self.retry_until = pos_gain, column_width, retry_until
        self.good_weight, self.bad_weight, self.dist_weight, self.reach_weight = good_weight, bad_weight, dist_weight, reach_weight
        scene = self.task.scene
        _, cavity_hi = scene.spoon.cavity
        # spoon centre x range the driver's bounds allow (its handle's end on the left, its right wall on the right)
        self.x_min = scene.domain.interior_lo[0]
        self.x_max = scene.domain.interior_hi[0] - (cavity_hi[0] + scene.spoon.thickness)
        self.phase = np.full(env.num_envs, self.DIVE)
        self.target = np.zeros(env.num_envs, dtype=int)  # per env: index of the target ball
        self._side = np.ones(env.num_envs)  # per env: +1/-1, the side of the aim the spoon dives at
        self._pick = np.ones(env.num_envs, dtype=bool)  # per env: choose a target at the next step

    def _target_ball(self, pos: np.ndarray, bad: np.ndarray, spoon_x: np.ndarray) -> np.ndarray:
        """``[B]`` index of the good ball with the best score (see the class docstring);
        ``spoon_x`` ``[B]``: the spoon centres' x (m)."""
        x = pos[..., 0]
        column = np.abs(x[:, :, None] - x[:, None, :]) < self.column_width * self.half_width  # [B, candidate, ball]
        score = self.good_weight * (column & ~bad[:, None, :]).sum(-1) - self.bad_weight * (column & bad[:, None, :]).sum(-1)
        aim = x - self.cavity_x  # spoon centre x that centres the cavity under each ball
        out_of_reach = np.maximum(self.x_min - aim, 0.0) + np.maximum(aim - self.x_max, 0.0)
        score = score - self.reach_weight * out_of_reach - self.dist_weight * np.abs(aim - spoon_x[:, None])
        return np.argmax(np.where(bad, -np.inf, score), axis=1)

    def actions(self) -> np.ndarray:
        solver, cfg = self.env.solver, self.task.config
        spoon, bodies = solver.driver_state(), solver.body_state()
        pos = bodies["position"]
        c, v = spoon["center"][:, 0], spoon["velocity"][:, 0]
        angle, omega = spoon["angle"][:, 0], spoon["angular_velocity"][:, 0, 0]
        steps, bad, phase = np.asarray(self.env.steps).reshape(-1), self.task.bad_balls, self.phase
        new = steps == 0  # a new episode starts over
        phase[new] = self.DIVE
        self._pick |= new
        self.target = np.where(self._pick, self._target_ball(pos, bad, c[:, 0]), self.target)
        ball = pos[np.arange(len(pos)), self.target]
        aim = np.clip(ball[:, 0] - self.cavity_x, self.x_min, self.x_max)
        side = np.full(len(c), 1.0 if self.side_offset >= 0 else -1.0)
        offset = abs(self.side_offset)
        side = np.where(aim + offset * side > self.x_max, -1.0, side)
        side = np.where(aim + offset * side < self.x_min, 1.0, side)
        self._side = np.where(self._pick, side, self._side)
        self._pick[:] = False
        start_x = np.clip(aim + offset * self._side, self.x_min, self.x_max)
        # spoon centre height (= the cavity's rim) under the ball, no deeper than the floor allows
        depth = np.maximum(ball[:, 1] - self.margin, self.floor + self.floor_gap - self.bottom)
        phase[(phase == self.DIVE) & (c[:, 1] < depth + self.PHASE_TOLERANCE)] = self.SWEEP
        phase[(phase == self.SWEEP) & (np.abs(c[:, 0] - aim) < self.AIM_TOLERANCE)] = self.RISE
        goal = np.asarray(cfg.goal)
        phase[(phase == self.RISE) & (c[:, 1] >= goal[1] - self.PHASE_TOLERANCE)] = self.HOLD
        no_good = ~(self.task.balls_in_spoon(solver, bodies, spoon) & ~bad).any(axis=1)
        retry = (phase == self.HOLD) & no_good & (steps < self.retry_until)
        phase[retry] = self.DIVE
        self._pick |= retry
        dive, sweep, rise = phase == self.DIVE, phase == self.SWEEP, phase == self.RISE
        target_x = np.select([dive, sweep, rise], [start_x, aim, aim], goal[0])
        max_vx = np.select([dive, sweep, rise], [self.move_speed, self.sweep_speed, self.sweep_speed], self.move_speed)
        target_y = np.select([dive, sweep, rise], [depth, depth, goal[1] + self.RISE_OVERSHOOT], goal[1])
        max_vy = np.select([dive, rise], [self.dive_speed, self.rise_speed], self.HOLD_SPEED)
        vx = np.clip(self.pos_gain * (target_x - c[:, 0]), -max_vx, max_vx)
        vy = np.clip(self.pos_gain * (target_y - c[:, 1]), -max_vy, max_vy)
        response = self.response_steps * solver.config.control_dt
        return self._action((vx - v[:, 0]) / response, (vy - v[:, 1]) / response, angle, omega)


class SqueezeHeuristic:
    """Squeeze fast, release slowly over the net.

    Per env: while a ball that is not yet in the net floats over the net's opening, let the walls
    out at ``release_speed`` (m/s; the surface sinks and the ball drops in between the posts
    without being dragged sideways); otherwise squeeze them in at full speed (the surface rises
    over the posts and the walls push the balls towards the centre). Each wall tracks its target
    speed with a proportional acceleration that closes the error in ``response_steps`` steps.

    Target variant (two walls): squeeze with the wall on the good balls' side only (the side of
    the mean x of the good balls not yet in the net, relative to the bad ones), so the good balls
    are pushed over the opening while the bad ones are pushed away from it, towards the open
    wall; release only while a good ball and no bad ball floats over the opening.
    """

    def __init__(self, env: FluidSolidEnv, release_speed: float = 0.25, response_steps: float = 3.0):
        self.env, self.task = env, env.task
        self.release_speed, self.response_steps = release_speed, response_steps

    def actions(self) -> np.ndarray:
        task, solver = self.task, self.env.solver
        cfg, scene = task.config, task.scene
        pos = solver.body_state()["position"]  # [B, n, 2]
        b = solver.num_envs
        in_net = task.in_net if task.in_net is not None else np.zeros(pos.shape[:2], dtype=bool)
        (lo, _), (hi, _) = scene.net_interior
        r = scene.ball_radius
        over = (pos[..., 0] > lo + 0.5 * r) & (pos[..., 0] < hi - 0.5 * r) & ~in_net
        squeezing = np.ones((b, scene.n_walls), dtype=bool)  # which walls squeeze when not releasing
        bad = task.bad_balls
        if bad is None:
            release = over.any(axis=1)
        else:
            release = (over & ~bad).any(axis=1) & ~(over & bad).any(axis=1)
            if scene.n_walls == 2:
                x, out = pos[..., 0], ~in_net
                good, bad_out = out & ~bad, out & bad
                good_x = (x * good).sum(axis=1) / np.maximum(good.sum(axis=1), 1)
                bad_x = (x * bad_out).sum(axis=1) / np.maximum(bad_out.sum(axis=1), 1)
                # the right wall when the good balls are right of the bad ones (or either group is all in)
                right_side = (good_x >= bad_x) | ~good.any(axis=1) | ~bad_out.any(axis=1)
                squeezing = np.stack([~right_side, right_side], axis=1)
        # inward speed per wall (+ = inward): release slowly, else squeeze or open at full speed
        inward_speed = np.where(release[:, None], -self.release_speed,
                                np.where(squeezing, cfg.max_speed, -cfg.max_speed))
        inward = np.array([1.0, -1.0][: scene.n_walls])  # +x is inward for the left wall, -x for the right
        target = inward_speed * inward[None, :]
        accel = (target - solver.wall_state()["velocity"]) / (self.response_steps * solver.config.control_dt)
        return np.clip(accel / cfg.accel_scale, -1.0, 1.0).astype(np.float32).reshape(b, scene.n_walls)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        return td.set("action", torch.as_tensor(self.actions(), device=td.device))


class BalanceHeuristic:
    """Balance: follow under the (lowest) body, nozzle upright, outflux by height.

    A jet hitting a body off its axis pushes it away from the axis, so the spout's target is the
    body's horizontal position offset by ``lead`` (s) times its horizontal velocity and by
    ``k_position`` times its distance from its target (away from the target), the offset
    clipped to ``max_offset`` (m) so the jet still hits the body: the jet then pushes the body
    back towards its target. The spout tracks it with PD accelerations (``kp`` 1/s^2, ``kd`` 1/s) and
    holds the nozzle straight up (``kp_angle``, ``kd_angle``). The outflux is ``hover`` plus
    ``k_height`` (1/m) times the height below the target minus ``k_speed`` (s/m) times the
    body's vertical velocity, clipped to [0, 1]: more jet when the body is low or falling; it
    fades linearly to 0 as the spout is ``aim_distance`` (m) or more from its target, so a jet
    arriving from the side does not fling the body away.
    Accelerations are divided by the task's scales and clipped to [-1, 1]. The gains were tuned
    on balance_ball at quality small (8 envs x 1000 steps); measured with them, 32 of 32 episodes
    keep each single body up to the 1000-step limit (docs/results/balance/README.md).
    """

    def __init__(self, env: FluidSolidEnv, lead: float = 0.15, k_position: float = 0.3, max_offset: float = 0.06,
                 kp: float = 20000.0, kd: float = 280.0, kp_angle: float = 900.0, kd_angle: float = 60.0,
                 hover: float = 0.25, k_height: float = 3.0, k_speed: float = 0.15, aim_distance: float = 0.1):
        self.env, self.task = env, env.task
        self.lead, self.k_position, self.max_offset, self.kp, self.kd = lead, k_position, max_offset, kp, kd
        self.kp_angle, self.kd_angle = kp_angle, kd_angle
        self.hover, self.k_height, self.k_speed, self.aim_distance = hover, k_height, k_speed, aim_distance

    def actions(self) -> np.ndarray:
        task, solver = self.task, self.env.solver
        bodies = solver.body_state()
        p, v = bodies["position"], bodies["velocity"]  # [B, n, 3]
        idx = np.arange(solver.num_envs)
        j = task.lower_body(p)
        return self.spout_action(task.spout, p[idx, j], v[idx, j], task.targets[j])

    def spout_action(self, spout, position: np.ndarray, velocity: np.ndarray, goal: np.ndarray,
                     outflux_floor: Optional[np.ndarray] = None) -> np.ndarray:
        """``[B, 4]``: one spout's action that holds the body at ``position``/``velocity`` (``[B, 3]``)
        towards ``goal`` (``[B, 3]``, m); ``outflux_floor`` (``[B]``) raises the outflux where set."""
        cfg = self.task.config
        offset = self.lead * velocity[:, [0, 2]] + self.k_position * (position[:, [0, 2]] - goal[:, [0, 2]])
        target = position[:, [0, 2]] + np.clip(offset, -self.max_offset, self.max_offset)
        accel = self.kp * (target - spout.center[:, [0, 2]]) - self.kd * spout.rates[:, :2]
        alpha = self.kp_angle * (0.5 * np.pi - spout.angle) - self.kd_angle * spout.rates[:, 2]
        outflux = self.hover + self.k_height * (goal[:, 1] - position[:, 1]) - self.k_speed * velocity[:, 1]
        if outflux_floor is not None:
            outflux = np.maximum(outflux, outflux_floor)
        miss = np.linalg.norm(target - spout.center[:, [0, 2]], axis=1)
        outflux = np.clip(outflux, 0.0, 1.0) * np.clip(1.0 - miss / self.aim_distance, 0.0, 1.0)
        scales = np.asarray(cfg.accel_scales)
        action = np.stack([accel[:, 0] / scales[0], accel[:, 1] / scales[1], alpha / scales[2],
                           2.0 * outflux - 1.0], axis=1)
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        return td.set("action", torch.as_tensor(self.actions(), device=td.device))


class TransportHeuristic(BalanceHeuristic):
    """Transport: the balance heuristic aimed at the current target p*: the spout stays under
    the ball offset away from the target (``k_position``), so the jet pushes the ball towards it
    (the balance gains, untuned for transport)."""

    def actions(self) -> np.ndarray:
        task = self.task
        p, v = task.read_bodies(self.env.solver)
        return self.spout_action(task.spout, p[:, 0], v[:, 0], task.targets)


class MusicHeuristic(BalanceHeuristic):
    """Music: spout j keeps ball j at the guide height under its target key and, ``launch_lead``
    control steps before the note, opens to at least ``launch_outflux`` so the ball rises to the
    keys; with no note left it hovers under the keyboard's centre."""

    def __init__(self, env: FluidSolidEnv, launch_lead: int = 25, launch_outflux: float = 0.7, **gains):
        super().__init__(env, **gains)
        self.launch_lead, self.launch_outflux = int(launch_lead), float(launch_outflux)

    def actions(self) -> np.ndarray:
        task, cfg = self.task, self.task.config
        p, v = task.read_bodies(self.env.solver)
        times, keys = task.target_notes()
        steps = self.env.steps
        actions = []
        for j, spout in enumerate(task.spouts):
            has = keys[:, j] >= 0
            key_x = np.where(has, task.key_centers[np.maximum(keys[:, j], 0)], np.mean(cfg.keyboard_x_range))
            goal = np.stack([key_x, np.full_like(key_x, cfg.guide_height), np.full_like(key_x, cfg.spawn[j][2])], axis=1)
            to_note = times[:, j] - steps
            launch = has & (to_note <= self.launch_lead) & (to_note >= -cfg.hit_window)
            actions.append(self.spout_action(spout, p[:, j], v[:, j], goal, np.where(launch, self.launch_outflux, 0.0)))
        return np.concatenate(actions, axis=1)


#: heuristic name -> policy class; a task names its own in ``heuristic_name``
HEURISTICS = {"balance": BalanceHeuristic, "music": MusicHeuristic, "scoop": ScoopHeuristic,
              "scoop_target": ScoopTargetHeuristic, "squeeze": SqueezeHeuristic, "transport": TransportHeuristic}


def make_heuristic(env: FluidSolidEnv):
    """The scripted policy that ``env``'s task names (its ``heuristic_name``, a key of
    :data:`HEURISTICS`); ValueError listing them for a task that names none or an unknown one."""
    name = env.task.heuristic_name
    if name not in HEURISTICS:
        raise ValueError(f"no heuristic for task {type(env.task).__name__} (heuristic_name={name!r}); "
                         f"have: {sorted(HEURISTICS)}")
    return HEURISTICS[name](env)
