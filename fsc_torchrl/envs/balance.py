"""Balance benchmark (paper section 5.3): a fluid spout keeps heavy solid bodies in the air.

``balance_ball``, ``balance_double_ball``, ``balance_cube``, ``balance_cross``,
``balance_octahedron``: one (two for double ball) body of density 4 over fluid of density 1
(:class:`fsc_torchrl.sim.scenes.BalanceScene`, the authors' 1.6 x 0.96 x 0.64 m domain, y up),
pushed by a spout on the floor whose jet is the only thing holding it up. Every shape has the
ball's volume, so the same mass (:func:`fsc_torchrl.sim.scenes.equal_volume_shape`).

Action ``[a0, a1, a2, a3]`` in [-1, 1] (reference notes B.3): a0 x-acceleration of the spout
(``accel_scales[0]`` m/s^2, |vx| <= ``max_rates[0]``), a1 z-acceleration (m/s^2, |vz| <=
``max_rates[1]``), a2 angular acceleration of the nozzle in the x-y plane (rad/s^2, |omega| <=
``max_rates[2]``), a3 outflux ``alpha = (a3 + 1) / 2``: the jet's disc has radius
``alpha * spout_radius`` at ``spout_speed``, so the emitted volume grows as alpha^2. The spout is
integrated over the substeps of a control step (semi-implicit Euler; a clamp at a range's end
also zeroes that rate, as the authors' ``solve_pipe``) and the solver's spout moves linearly
to the reached pose over the step.

Reward (paper Eq. 6, summed over bodies)::

    r = sum_j  w1 exp(-k_p |p*_j - p_j|^2) + w2 exp(-k_v |v_j|^2) - w3 I_bound(p_j)

with the targets p*, the sharpness ``k_p`` (1/m^2) and ``k_v`` (s^2/m^2) and ``I_bound`` = 1 when
the body's centre leaves the box ``bounds``; the episode then terminates (the paper's keep
time is the steps until a body hits a bound). Sub-goal Omega (FEDG): the spout within
``subgoal_radius`` of the body in the horizontal x-z plane (the paper's "XY" in its z-up
frame), for two bodies of the lower one; ``subgoal_reward`` = r_Omega inside, 0 outside.

Observation (blocks of :attr:`BalanceTask.observation_layout`): ``body_positions`` (m),
``body_velocities`` (0.1 x m/s, as the 2D tasks), ``targets`` p* (m), ``spout`` ``[cx, cy,
cz, angle, 0.1 vx, 0.1 vz, 0.1 omega, alpha]``. Orientation is not observed (as in the
authors' code), so a controller trained on the ball runs unchanged on every shape (Table 3).

Metrics: ``keep_time`` (the episode's steps so far: at its end, the steps until a body hit a
bound, or the time limit),
``bound_hit``, ``height_error`` and ``spout_distance`` (means over the episode so far of
|y - y*| over the bodies and of the horizontal spout-to-(lower-)body distance, m),
``in_subgoal``.

Differences from the authors' code (reference notes B.1-B.4, D.8-D.13), following the paper:
the bodies are rigid in positions and velocities (the code projected positions only); the
reward keeps the code's relative weights 2.5 : 1.5 : 25 scaled by 0.1 (the code also divided by
50, which left r_Omega = 0.05 dominating), squares the speed as Eq. 6 (the code: exp(-2|v|)),
uses an isotropic position term (the code weighted x twice) and penalises and terminates a hit
on any face of the bound box (the code: only the bottom; at the other faces it reflected the
body's velocity by hand, an impulse from nowhere); the observed targets are p* (the code:
the spawn points) and velocities are scaled as in the 2D tasks; every episode resets the step
count, the spout pose and the outflux (the code kept the outflux and the count across resets);
the outflux ramps over the control step (the code: over its first 1 ms); a substep count that
divides the 4 ms control step (20, the code's ``int(4e-3 // 2e-4)`` gave 19); emission never
hangs on a full pool; spawns are jittered by ``spawn_jitter`` in x and z (the code: none).
"""

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..sim import MPMSolver, SolverConfig
from ..sim.scenes import BODY_SHAPES, BalanceScene
from .ball_tasks import BALL_VELOCITY_SCALE, ObservationBlock, ObservationLayout
from .base import FluidTask, TaskOutput

#: env quality -> resolution factor of :class:`BalanceScene` (80 x 48 x 32 and 40 x 24 x 16 grids)
QUALITIES = {"paper": 1.0, "small": 0.5}
SPOUT_OBSERVATION_SCALE = 0.1  #: the spout's rates (m/s, rad/s) are observed x 0.1 (the code's)


@dataclass
class BalanceConfig:
    """Balance task parameters (SI units; y is up)."""

    quality: str = "small"  #: "paper" (dx 0.02 m, 20 000-particle pool) or "small" (dx 0.04 m, 2 500)
    shape: str = "ball"  #: body shape, one of fsc_torchrl.sim.scenes.BODY_SHAPES
    n_bodies: int = 1  #: 1 or 2 (double ball)
    max_steps: int = 1000  #: episode length (control steps of 4 ms)
    spawn: tuple = ((0.75, 0.75, 0.32), (0.95, 0.73, 0.32))  #: m, body centres at reset (the first n_bodies)
    spawn_jitter: float = 0.02  #: m, uniform displacement of each spawn in x and z
    targets: tuple = ((0.75, 0.55, 0.32), (0.95, 0.55, 0.32))  #: m, p* per body
    weights: tuple = (0.25, 0.15, 2.5)  #: w1 position, w2 velocity, w3 bound penalty (per body)
    position_sharpness: float = 30.0  #: k_p (1/m^2)
    velocity_sharpness: float = 1.0  #: k_v (s^2/m^2)
    bounds: tuple = ((0.6, 0.25, 0.12), (1.1, 0.85, 0.52))  #: m, box the body centres must stay in
    subgoal_radius: float = 0.05  #: m, d-bar of Omega (horizontal spout-to-body distance)
    subgoal_reward: float = 0.4  #: r_Omega inside Omega (one body's best task reward per step)
    accel_scales: tuple = (1600.0, 400.0, 2000.0)  #: a0, a1 -> m/s^2 (x, z); a2 -> rad/s^2
    max_rates: tuple = (20.0, 5.0, 25.0)  #: |vx|, |vz| (m/s), |omega| (rad/s)
    spout_x_range: tuple = (0.55, 1.15)  #: m
    spout_z_range: tuple = (0.14, 0.50)  #: m
    angle_range: tuple = (1.0, 2.2)  #: rad, nozzle direction (cos a, sin a, 0)
    initial_outflux: float = 0.0  #: alpha at reset (the spout starts closed)
    ball_density: float = 4.0  #: kg/m^3 (fluid: 1.0)

    def __post_init__(self):
        if self.quality not in QUALITIES:
            raise ValueError(f"unknown quality {self.quality!r}; valid: {sorted(QUALITIES)}")
        if self.shape not in BODY_SHAPES:
            raise ValueError(f"unknown shape {self.shape!r}; valid: {list(BODY_SHAPES)}")
        n_max = min(len(self.spawn), len(self.targets))
        if not (int(self.n_bodies) == self.n_bodies and 1 <= self.n_bodies <= n_max):
            raise ValueError(f"n_bodies must be an integer in 1..{n_max} (one spawn and target each), "
                             f"got {self.n_bodies!r}")
        if int(self.max_steps) != self.max_steps or self.max_steps < 1:
            raise ValueError(f"max_steps must be a positive integer, got {self.max_steps!r}")
        for name in ("accel_scales", "max_rates"):
            v = np.asarray(getattr(self, name), dtype=np.float64)
            if v.shape != (3,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise ValueError(f"{name} must be 3 positive numbers, got {getattr(self, name)!r}")
        for name in ("spout_x_range", "spout_z_range", "angle_range"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"{name} must be (lo, hi) with lo < hi, got {getattr(self, name)!r}")
        lo, hi = (np.asarray(b, dtype=np.float64) for b in self.bounds)
        if lo.shape != (3,) or hi.shape != (3,) or np.any(hi <= lo):
            raise ValueError(f"bounds must be ((x, y, z) lo, (x, y, z) hi) with lo < hi, got {self.bounds!r}")
        for name in ("spawn_jitter", "subgoal_radius", "position_sharpness", "velocity_sharpness"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if not 0.0 <= self.initial_outflux <= 1.0:
            raise ValueError(f"initial_outflux must be in [0, 1], got {self.initial_outflux!r}")


class SpoutKinematics:
    """The spout's pose and rates for every env, driven by accelerations (NumPy)."""

    def __init__(self, num_envs: int, center, angle: float, outflux: float):
        self.center0, self.angle0, self.outflux0 = np.asarray(center, dtype=np.float64), float(angle), float(outflux)
        self.center = np.tile(self.center0, (num_envs, 1))  # [B, 3] m
        self.angle = np.full(num_envs, self.angle0)  # rad
        self.rates = np.zeros((num_envs, 3))  # vx, vz (m/s), omega (rad/s)
        self.outflux = np.full(num_envs, self.outflux0)

    def reset(self, ids) -> None:
        self.center[ids] = self.center0
        self.angle[ids] = self.angle0
        self.rates[ids] = 0.0
        self.outflux[ids] = self.outflux0

    def advance(self, action: np.ndarray, cfg: BalanceConfig, dt: float, substeps: int) -> None:
        """Integrate one control step of ``substeps`` x ``dt`` under the accelerations of ``action``."""
        accel = action[:, :3].astype(np.float64) * np.asarray(cfg.accel_scales)
        max_rates = np.asarray(cfg.max_rates)
        ranges = (cfg.spout_x_range, cfg.spout_z_range, cfg.angle_range)
        for _ in range(substeps):
            self.rates = np.clip(self.rates + dt * accel, -max_rates, max_rates)
            coords = (self.center[:, 0], self.center[:, 2], self.angle)
            for axis, (value, (lo, hi)) in enumerate(zip(coords, ranges)):
                value += dt * self.rates[:, axis]  # in place: center/angle columns
                clamped = (value < lo) | (value > hi)
                np.clip(value, lo, hi, out=value)
                self.rates[clamped, axis] = 0.0
        self.outflux = np.clip(0.5 * (action[:, 3].astype(np.float64) + 1.0), 0.0, 1.0)

    @property
    def direction(self) -> np.ndarray:
        return np.stack([np.cos(self.angle), np.sin(self.angle), np.zeros_like(self.angle)], axis=1)


class BalanceTask(FluidTask):
    #: env quality -> resolution factor (80 x 48 x 32 / 40 x 24 x 16 grids)
    QUALITIES = QUALITIES
    heuristic_name = "balance"
    defines_subgoal = True
    metric_keys = ("keep_time", "bound_hit", "height_error", "spout_distance", "in_subgoal")

    def __init__(self, config: BalanceConfig = BalanceConfig()):
        self.config = config
        n = int(config.n_bodies)
        self.n_bodies = n
        self.scene = BalanceScene(quality=QUALITIES[config.quality], body_shape=config.shape,
                                  body_centers=tuple(tuple(c) for c in config.spawn[:n]),
                                  spawn_jitter=float(config.spawn_jitter), ball_density=config.ball_density,
                                  initial_outflux=float(config.initial_outflux))
        self.targets = np.asarray(config.targets[:n], dtype=np.float64)  # [n, 3]
        self.max_steps = int(config.max_steps)
        self.observation_layout = ObservationLayout([
            ObservationBlock("body_positions", 3 * n), ObservationBlock("body_velocities", 3 * n),
            ObservationBlock("targets", 3 * n), ObservationBlock("spout", 8)])
        self._spout: Optional[SpoutKinematics] = None
        self._sums = None  # [B, 2] running sums of height error and spout distance
        self._counted = None  # [B] last step added to the sums

    @property
    def action_dim(self) -> int:
        return 4

    @property
    def observation_dim(self) -> int:
        return self.observation_layout.dim

    def build_scene(self, rng):
        return self.scene.build(rng)

    def solver_config(self) -> SolverConfig:
        return self.scene.solver_config()

    # -- per-env state ------------------------------------------------------------------------
    def _ensure_episode_state(self, num_envs: int) -> None:
        if self._spout is None or len(self._spout.angle) != num_envs:
            s = self.scene
            self._spout = SpoutKinematics(num_envs, s.spout_center, s.spout_angle, self.config.initial_outflux)
            self._sums = np.zeros((num_envs, 2))
            self._counted = np.zeros(num_envs, dtype=np.int64)

    def on_reset(self, solver, env_ids, rngs):
        self._ensure_episode_state(solver.num_envs)
        self._spout.reset(env_ids)
        self._sums[env_ids] = 0.0
        self._counted[env_ids] = 0

    @property
    def spout(self) -> SpoutKinematics:
        """The spout kinematics of every env (sized at the first reset or evaluation)."""
        if self._spout is None:
            raise RuntimeError("the spout state is sized at the env's first reset")
        return self._spout

    # -- action -------------------------------------------------------------------------------
    def apply_action(self, solver: MPMSolver, action: np.ndarray) -> None:
        self._ensure_episode_state(solver.num_envs)
        sp, s = self._spout, self.scene
        sp.advance(action, self.config, solver.config.dt, solver.config.substeps)
        b = solver.num_envs
        solver.set_spout_commands(sp.center[:, None, :].astype(np.float32), sp.direction[:, None, :].astype(np.float32),
                                  np.full((b, 1), s.spout_speed, np.float32),
                                  (s.spout_radius * sp.outflux)[:, None].astype(np.float32))

    # -- evaluation ---------------------------------------------------------------------------
    def lower_body(self, positions: np.ndarray) -> np.ndarray:
        """``[B]`` index of the lowest body (Omega's j*)."""
        return np.argmin(positions[..., 1], axis=1)

    def evaluate(self, solver, steps) -> TaskOutput:
        cfg, b = self.config, solver.num_envs
        self._ensure_episode_state(b)
        bodies = solver.body_state()
        p, v = bodies["position"].astype(np.float64), bodies["velocity"].astype(np.float64)  # [B, n, 3]
        lo, hi = (np.asarray(x) for x in cfg.bounds)
        out = np.any((p < lo) | (p > hi), axis=2)  # [B, n]
        w1, w2, w3 = cfg.weights
        per_body = (w1 * np.exp(-cfg.position_sharpness * np.sum((self.targets - p) ** 2, axis=2))
                    + w2 * np.exp(-cfg.velocity_sharpness * np.sum(v**2, axis=2)) - w3 * out)
        sp = self._spout
        j = self.lower_body(p)
        lower = p[np.arange(b), j]  # [B, 3]
        distance = np.hypot(sp.center[:, 0] - lower[:, 0], sp.center[:, 2] - lower[:, 2])
        in_subgoal = distance <= cfg.subgoal_radius
        height_error = np.abs(p[..., 1] - self.targets[:, 1]).mean(axis=1)
        steps = np.asarray(steps)
        fresh = steps > self._counted  # evaluated once per step (a partial reset re-evaluates the others)
        self._sums[fresh] += np.stack([height_error, distance], axis=1)[fresh]
        self._counted[fresh] = steps[fresh]
        means = np.where(steps[:, None] > 0, self._sums / np.maximum(steps, 1)[:, None],
                         np.stack([height_error, distance], axis=1))
        hit = out.any(axis=1)
        k = SPOUT_OBSERVATION_SCALE
        spout_obs = np.concatenate([sp.center, sp.angle[:, None], k * sp.rates, sp.outflux[:, None]], axis=1)
        parts = {"body_positions": p.reshape(b, -1), "body_velocities": BALL_VELOCITY_SCALE * v.reshape(b, -1),
                 "targets": np.tile(self.targets.reshape(1, -1), (b, 1)), "spout": spout_obs}
        metrics = {"keep_time": steps, "bound_hit": hit,
                   "height_error": means[:, 0], "spout_distance": means[:, 1], "in_subgoal": in_subgoal}
        return TaskOutput(observation=self.observation_layout.assemble(parts), reward=per_body.sum(axis=1),
                          terminated=hit, metrics=metrics,
                          subgoal_reward=np.where(in_subgoal, cfg.subgoal_reward, 0.0))
