"""Transport benchmark (paper section 5.4): one spout carries a ball from target to target.

``transport_x`` and ``transport_3d`` run on the balance scene (the spout family,
:mod:`fsc_torchrl.envs.spout_family`: same spout, ball and walls; action ``[a0, a1, a2, a3]``).
The paper gives no sizes or times for these tasks and the authors' code has none; what we chose:

* **Targets.** X axis (``variant="x"``): p* = (x*, ``target_height``, ``target_depth``) with x*
  uniform in ``target_x_range`` and at least ``min_target_shift`` from the previous x* (or from the
  spawn), so every target is a real move. 3D (``variant="3d"``): the box ``cell_box`` split into
  ``cells`` = 3 x 2 x 2 cubes along x, y, z; p* is the centre of a random cell other than the
  current one. The 3D box lies inside the fluid slab (z 0.17-0.47 m) and below the bound box's
  top, so every cell centre can be held.
* **Reaching.** A target is reached when ``|x - x*| < reach_radius`` (X axis: the task is the x
  position, y and z are "kept relatively stable" by the reward's position term) or ``|p - p*| <
  reach_radius`` (3D). A reached target is replaced at once. A target not reached within
  ``reach_steps`` control steps ends the episode (X axis, as the paper: "otherwise we simply
  terminate") or is replaced (3D, ``on_timeout="redraw"``: the paper re-targets "at fixed time
  intervals" and Eq. 7 has no failure term).
* **Reward** (``weights`` = w1, w2; ``sharpness`` as the balance tasks)::

      X axis:  r = w1 exp(-k_p |p* - p|^2) + w2 exp(-k_v |v|^2) - w3 I(|x* - x| > d_x) - w_b I_bound
      3D:      r = w1 exp(-k_p |p* - p|^2) + w2 exp(-k_v |v|^2)                        - w_b I_bound

  with w3 = ``miss_penalty``, d_x = ``block_size[0]``, and the bound penalty w_b =
  ``bound_penalty`` when the ball leaves ``bounds`` (the episode then terminates, as balance:
  a ball that fell cannot be transported; the paper's equations leave falling out).
* **Sub-goal Omega** (FEDG): the ball in the block of the target, the paper's
  ``|x - (floor(x*/d_x) + 1/2) d_x| < d_x / 2`` (and the same in z with d_z for 3D;
  ``block_size`` = (d_x, d_z)). ``subgoal_reward`` = r_Omega inside, 0 outside. In 3D the blocks
  are the target cells' x-z extents (``block_size`` is derived from ``cell_box`` and ``cells``;
  the paper: "the target cube of size <d_x, d_z> in the horizontal XZ-plane").

Observation (blocks): ``body_positions`` (m), ``body_velocities`` (0.1 x m/s), ``targets`` p*
(m), ``time_left`` (the fraction of ``reach_steps`` left for the current target), ``spout`` (as
balance).

Metrics: ``keep_time`` (steps so far), ``bound_hit``, ``targets_reached`` (so far in the
episode), ``time_to_reach`` (mean control steps per reached target so far; 0 before the first),
``timed_out`` (the episode ended on a missed target), ``in_subgoal``.
"""

from dataclasses import dataclass

import numpy as np

from .ball_tasks import BALL_VELOCITY_SCALE, ObservationBlock, ObservationLayout
from .base import TaskOutput
from .spout_family import SpoutFamilyConfig, SpoutTask, check_non_negative, check_range

VARIANTS = ("x", "3d")
TARGET_COLOR = (230, 140, 20)  #: the target's square in rendered frames
TIMEOUT_RULES = ("terminate", "redraw")


@dataclass
class TransportConfig(SpoutFamilyConfig):
    """Transport task parameters (SI units; y is up); the family's options in :class:`SpoutFamilyConfig`."""

    variant: str = "x"  #: "x" (transport along x) or "3d" (to the centres of 3 x 2 x 2 cells)
    bounds: tuple = ((0.5, 0.25, 0.12), (1.2, 0.85, 0.52))  #: m, box the ball centre must stay in
    spout_x_range: tuple = (0.45, 1.25)  #: m
    target_x_range: tuple = (0.65, 1.05)  #: m, x* of the X-axis variant
    target_height: float = 0.55  #: m, y* of the X-axis variant
    target_depth: float = 0.32  #: m, z* of the X-axis variant
    min_target_shift: float = 0.15  #: m, a new x* lies at least this far from the previous one
    cell_box: tuple = ((0.6, 0.4, 0.2), (1.1, 0.76, 0.44))  #: m, the box the 3D variant's cells split
    cells: tuple = (3, 2, 2)  #: cells of cell_box along x, y, z
    reach_radius: float = 0.04  #: m, |x - x*| (X axis) or |p - p*| (3D) below which a target is reached
    reach_steps: int = 250  #: control steps allowed per target (1 s)
    on_timeout: str = "terminate"  #: a target not reached in time: "terminate" the episode or "redraw" it
    weights: tuple = (0.25, 0.15)  #: w1 position, w2 velocity
    miss_penalty: float = 0.1  #: w3, per step while |x* - x| > block_size[0] (X axis only)
    bound_penalty: float = 2.5  #: w_b, when the ball leaves bounds (the episode ends)
    block_size: tuple = (0.1, 0.1)  #: m, (d_x, d_z) of Omega's blocks (X axis; 3D uses the cells')
    subgoal_reward: float = 0.4  #: r_Omega inside Omega

    def __post_init__(self):
        super().__post_init__()
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown transport variant {self.variant!r}; valid: {list(VARIANTS)}")
        if self.on_timeout not in TIMEOUT_RULES:
            raise ValueError(f"unknown on_timeout {self.on_timeout!r}; valid: {list(TIMEOUT_RULES)}")
        if self.n_bodies != 1:
            raise ValueError(f"transport carries one ball, got n_bodies={self.n_bodies!r}")
        check_range("target_x_range", self.target_x_range)
        lo, hi = self.target_x_range
        if not 0 <= self.min_target_shift < 0.5 * (hi - lo):
            raise ValueError(f"min_target_shift must be in [0, half of target_x_range's width {0.5 * (hi - lo):g}), "
                             f"got {self.min_target_shift!r}")
        cells = np.asarray(self.cells)
        if cells.shape != (3,) or np.any(cells < 1) or np.any(cells != np.round(cells)) or cells.prod() < 2:
            raise ValueError(f"cells must be 3 positive integers (x, y, z) with at least 2 cells, got {self.cells!r}")
        box_lo, box_hi = (np.asarray(b, dtype=np.float64) for b in self.cell_box)
        if box_lo.shape != (3,) or box_hi.shape != (3,) or np.any(box_hi <= box_lo):
            raise ValueError(f"cell_box must be ((x, y, z) lo, (x, y, z) hi) with lo < hi, got {self.cell_box!r}")
        if int(self.reach_steps) != self.reach_steps or self.reach_steps < 1:
            raise ValueError(f"reach_steps must be a positive integer, got {self.reach_steps!r}")
        for name in ("reach_radius", "miss_penalty", "bound_penalty", "subgoal_reward"):
            check_non_negative(name, getattr(self, name))
        if len(self.weights) != 2:
            raise ValueError(f"weights must be (w1 position, w2 velocity), got {self.weights!r}")
        if np.asarray(self.block_size).shape != (2,) or not np.all(np.asarray(self.block_size) > 0):
            raise ValueError(f"block_size must be two positive lengths (d_x, d_z), got {self.block_size!r}")


class TransportTask(SpoutTask):
    heuristic_name = "transport"
    defines_subgoal = True
    metric_keys = ("keep_time", "bound_hit", "targets_reached", "time_to_reach", "timed_out", "in_subgoal")

    def __init__(self, config: TransportConfig = TransportConfig()):
        super().__init__(config)
        self.three_d = config.variant == "3d"
        lo, hi = (np.asarray(b, dtype=np.float64) for b in config.cell_box)
        self.cell_size = (hi - lo) / np.asarray(config.cells)
        counts = [int(c) for c in config.cells]
        grid = np.stack(np.meshgrid(*[np.arange(c) for c in counts], indexing="ij"), axis=-1).reshape(-1, 3)
        self.cell_centers = lo + (grid + 0.5) * self.cell_size  #: [n_cells, 3] m, the 3D variant's targets
        self.observation_layout = ObservationLayout([
            ObservationBlock("body_positions", 3), ObservationBlock("body_velocities", 3),
            ObservationBlock("targets", 3), ObservationBlock("time_left", 1), ObservationBlock("spout", 8)])
        self._target = None  # [B, 3] p*
        self._cell = None  # [B] the target's cell (3D)
        self._drawn_at = None  # [B] step the target was drawn at
        self._reached = None  # [B] targets reached in the episode
        self._reach_time = None  # [B] sum of their times (steps)
        self._timed_out = None  # [B] the episode ended on a missed target

    def _allocate_episode_state(self, num_envs: int) -> None:
        super()._allocate_episode_state(num_envs)
        cfg = self.config
        self._target = np.tile([np.mean(cfg.target_x_range), cfg.target_height, cfg.target_depth], (num_envs, 1))
        self._cell = np.zeros(num_envs, dtype=np.int64)
        self._drawn_at = np.zeros(num_envs, dtype=np.int64)
        self._reached = np.zeros(num_envs, dtype=np.int64)
        self._reach_time = np.zeros(num_envs, dtype=np.int64)
        self._timed_out = np.zeros(num_envs, dtype=bool)

    def on_reset(self, solver, env_ids, rngs):
        super().on_reset(solver, env_ids, rngs)
        spawn_x = float(self.config.spawn[0][0])
        for i in env_ids:
            self._target[i] = self._draw(i, previous_x=spawn_x, previous_cell=-1)
        self._drawn_at[env_ids] = 0
        self._reached[env_ids] = 0
        self._reach_time[env_ids] = 0
        self._timed_out[env_ids] = False

    @property
    def targets(self) -> np.ndarray:
        """``[B, 3]`` (m): every env's current target p* (a copy)."""
        if self._target is None:
            raise RuntimeError("the targets are drawn at the env's first reset")
        return self._target.copy()

    def _draw(self, env: int, previous_x: float, previous_cell: int) -> np.ndarray:
        """A new target for ``env`` from its own generator."""
        cfg, rng = self.config, self._rngs[env]
        if self.three_d:
            choices = [c for c in range(len(self.cell_centers)) if c != previous_cell]
            self._cell[env] = choices[int(rng.integers(len(choices)))]
            return self.cell_centers[self._cell[env]].copy()
        lo, hi = cfg.target_x_range
        # uniform on the part of the range at least min_target_shift from previous_x (one draw)
        left = np.clip(previous_x - cfg.min_target_shift, lo, hi) - lo
        right = hi - np.clip(previous_x + cfg.min_target_shift, lo, hi)
        u = rng.random() * (left + right)
        x = lo + u if u < left else hi - (left + right - u)
        return np.array([x, cfg.target_height, cfg.target_depth])

    def decorate_frames(self, frames: np.ndarray, domain_size) -> np.ndarray:
        """The current target drawn as a square of side 2 ``reach_radius`` (front view: x, y)."""
        if self._target is None:
            return frames
        frames = frames.copy()
        b, height, width = frames.shape[:3]
        r = self.config.reach_radius
        for i in range(b):
            x, y = self._target[i, 0], self._target[i, 1]
            c0, c1 = (int(np.clip(round(u / domain_size[0] * width), 0, width - 1)) for u in (x - r, x + r))
            r0, r1 = (int(np.clip(round(height - u / domain_size[1] * height), 0, height - 1)) for u in (y + r, y - r))
            for rows, cols in ((slice(r0, r1 + 1), [c0, c1]), ([r0, r1], slice(c0, c1 + 1))):
                frames[i, rows, cols] = TARGET_COLOR
        return frames

    def in_block(self, positions: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """``[B]``: Omega, the ball (``positions [B, 3]``) in the block of its target."""
        if self.three_d:
            lo = np.asarray(self.config.cell_box[0])
            size = self.cell_size[[0, 2]]
            rel_p, rel_t = positions[:, [0, 2]] - lo[[0, 2]], targets[:, [0, 2]] - lo[[0, 2]]
        else:
            size = np.asarray(self.config.block_size[:1])
            rel_p, rel_t = positions[:, :1], targets[:, :1]
        centre = (np.floor(rel_t / size) + 0.5) * size
        return np.all(np.abs(rel_p - centre) < 0.5 * size, axis=1)

    def evaluate(self, solver, steps) -> TaskOutput:
        cfg, b = self.config, solver.num_envs
        self._ensure_episode_state(b)
        p3, v3 = self.read_bodies(solver)
        p, v = p3[:, 0], v3[:, 0]  # [B, 3]
        out = self.out_of_bounds(p3)[:, 0]
        target = self._target.copy()  # the targets this state is scored against
        w1, w2 = cfg.weights
        reward = (w1 * np.exp(-cfg.position_sharpness * np.sum((target - p) ** 2, axis=1))
                  + w2 * np.exp(-cfg.velocity_sharpness * np.sum(v**2, axis=1)) - cfg.bound_penalty * out)
        x_miss = np.abs(target[:, 0] - p[:, 0]) > cfg.block_size[0]
        if not self.three_d:
            reward = reward - cfg.miss_penalty * x_miss
        in_subgoal = self.in_block(p, target)
        steps = np.asarray(steps)
        distance = np.linalg.norm(target - p, axis=1) if self.three_d else np.abs(target[:, 0] - p[:, 0])
        for i in np.flatnonzero(self.fresh_steps(steps)):
            elapsed = steps[i] - self._drawn_at[i]
            if distance[i] < cfg.reach_radius:
                self._reached[i] += 1
                self._reach_time[i] += elapsed
            elif elapsed >= cfg.reach_steps:
                if cfg.on_timeout == "terminate":
                    self._timed_out[i] = True
                    continue
            else:
                continue
            self._target[i] = self._draw(i, previous_x=target[i, 0], previous_cell=int(self._cell[i]))
            self._drawn_at[i] = steps[i]
        time_left = 1.0 - (steps - self._drawn_at) / cfg.reach_steps
        parts = {"body_positions": p, "body_velocities": BALL_VELOCITY_SCALE * v, "targets": self._target,
                 "time_left": time_left[:, None], "spout": self.spout_observation()}
        metrics = {"keep_time": steps, "bound_hit": out, "targets_reached": self._reached,
                   "time_to_reach": self._reach_time / np.maximum(self._reached, 1), "timed_out": self._timed_out,
                   "in_subgoal": in_subgoal}
        return TaskOutput(observation=self.observation_layout.assemble(parts), reward=reward,
                          terminated=out | self._timed_out, metrics=metrics,
                          subgoal_reward=np.where(in_subgoal, cfg.subgoal_reward, 0.0))


__all__ = ["TIMEOUT_RULES", "TransportConfig", "TransportTask", "VARIANTS"]
