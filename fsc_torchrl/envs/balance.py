"""Balance benchmark (paper section 5.3): a fluid spout keeps heavy solid bodies in the air.

``balance_ball``, ``balance_double_ball``, ``balance_cube``, ``balance_cross``,
``balance_octahedron``: one (two for double ball) body of density 4 over fluid of density 1
(:class:`fsc_torchrl.sim.scenes.BalanceScene`, the authors' 1.6 x 0.96 x 0.64 m domain, y up),
pushed by a spout on the floor whose jet is the only thing holding it up. Every shape has the
ball's volume, so the same mass (:func:`fsc_torchrl.sim.scenes.equal_volume_shape`).

Action ``[a0, a1, a2, a3]`` in [-1, 1]: the spout's x and z accelerations, the nozzle's angular
acceleration and the outflux (:mod:`fsc_torchrl.envs.spout_family`, which the transport and music
tasks share).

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

import numpy as np

from .ball_tasks import BALL_VELOCITY_SCALE, ObservationBlock, ObservationLayout
from .base import TaskOutput
from .spout_family import QUALITIES, SpoutFamilyConfig, SpoutKinematics, SpoutTask, check_non_negative


@dataclass
class BalanceConfig(SpoutFamilyConfig):
    """Balance task parameters (SI units; y is up); the family's options in :class:`SpoutFamilyConfig`."""

    targets: tuple = ((0.75, 0.55, 0.32), (0.95, 0.55, 0.32))  #: m, p* per body
    weights: tuple = (0.25, 0.15, 2.5)  #: w1 position, w2 velocity, w3 bound penalty (per body)
    subgoal_radius: float = 0.05  #: m, d-bar of Omega (horizontal spout-to-body distance)
    subgoal_reward: float = 0.4  #: r_Omega inside Omega (one body's best task reward per step)

    def __post_init__(self):
        super().__post_init__()
        check_non_negative("subgoal_radius", self.subgoal_radius)

    def _max_bodies(self) -> int:
        return min(len(self.spawn), len(self.targets))


class BalanceTask(SpoutTask):
    heuristic_name = "balance"
    defines_subgoal = True
    metric_keys = ("keep_time", "bound_hit", "height_error", "spout_distance", "in_subgoal")

    def __init__(self, config: BalanceConfig = BalanceConfig()):
        super().__init__(config)
        n = self.n_bodies
        self.targets = np.asarray(config.targets[:n], dtype=np.float64)  # [n, 3]
        self.observation_layout = ObservationLayout([
            ObservationBlock("body_positions", 3 * n), ObservationBlock("body_velocities", 3 * n),
            ObservationBlock("targets", 3 * n), ObservationBlock("spout", 8 * self.n_spouts)])
        self._sums = None  # [B, 2] running sums of height error and spout distance

    def _allocate_episode_state(self, num_envs: int) -> None:
        super()._allocate_episode_state(num_envs)
        self._sums = np.zeros((num_envs, 2))

    def on_reset(self, solver, env_ids, rngs):
        super().on_reset(solver, env_ids, rngs)
        self._sums[env_ids] = 0.0

    # -- evaluation ---------------------------------------------------------------------------
    def lower_body(self, positions: np.ndarray) -> np.ndarray:
        """``[B]`` index of the lowest body (Omega's j*)."""
        return np.argmin(positions[..., 1], axis=1)

    def evaluate(self, solver, steps) -> TaskOutput:
        cfg, b = self.config, solver.num_envs
        self._ensure_episode_state(b)
        p, v = self.read_bodies(solver)  # [B, n, 3]
        out = self.out_of_bounds(p)  # [B, n]
        w1, w2, w3 = cfg.weights
        per_body = (w1 * np.exp(-cfg.position_sharpness * np.sum((self.targets - p) ** 2, axis=2))
                    + w2 * np.exp(-cfg.velocity_sharpness * np.sum(v**2, axis=2)) - w3 * out)
        sp = self.spout
        j = self.lower_body(p)
        lower = p[np.arange(b), j]  # [B, 3]
        distance = np.hypot(sp.center[:, 0] - lower[:, 0], sp.center[:, 2] - lower[:, 2])
        in_subgoal = distance <= cfg.subgoal_radius
        height_error = np.abs(p[..., 1] - self.targets[:, 1]).mean(axis=1)
        steps = np.asarray(steps)
        fresh = self.fresh_steps(steps)  # evaluated once per step (a partial reset re-evaluates the others)
        self._sums[fresh] += np.stack([height_error, distance], axis=1)[fresh]
        means = np.where(steps[:, None] > 0, self._sums / np.maximum(steps, 1)[:, None],
                         np.stack([height_error, distance], axis=1))
        hit = out.any(axis=1)
        parts = {"body_positions": p.reshape(b, -1), "body_velocities": BALL_VELOCITY_SCALE * v.reshape(b, -1),
                 "targets": np.tile(self.targets.reshape(1, -1), (b, 1)), "spout": self.spout_observation()}
        metrics = {"keep_time": steps, "bound_hit": hit,
                   "height_error": means[:, 0], "spout_distance": means[:, 1], "in_subgoal": in_subgoal}
        return TaskOutput(observation=self.observation_layout.assemble(parts), reward=per_body.sum(axis=1),
                          terminated=hit, metrics=metrics,
                          subgoal_reward=np.where(in_subgoal, cfg.subgoal_reward, 0.0))


__all__ = ["QUALITIES", "BalanceConfig", "BalanceTask", "SpoutKinematics"]
