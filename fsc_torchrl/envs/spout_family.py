"""What the 3D spout tasks share (balance, transport, music): the scene, the spouts a policy drives,
and the bodies it reads.

Every task of the family runs on :class:`fsc_torchrl.sim.scenes.BalanceScene` (the authors' 1.6 x
0.96 x 0.64 m domain, y up; spout, bodies and walls as the balance tasks), with one or more
spouts on the floor (``spout_starts``). Spout k reads ``action[:, 4k:4k + 4]`` = ``[a0, a1, a2,
a3]`` in [-1, 1] (reference notes B.3): a0 x-acceleration (``accel_scales[0]`` m/s^2, |vx| <=
``max_rates[0]``), a1 z-acceleration (m/s^2, |vz| <= ``max_rates[1]``), a2 angular acceleration of
the nozzle in the x-y plane (rad/s^2, |omega| <= ``max_rates[2]``), a3 outflux ``alpha = (a3 + 1) /
2``: the jet's disc has radius ``alpha * spout_radius`` at ``spout_speed``, so the emitted volume
grows as alpha^2. The spout is integrated over the substeps of a control step (semi-implicit
Euler; a clamp at a range's end also zeroes that rate, as the authors' ``solve_pipe``) and the
solver's spout moves linearly to the reached pose over the step.

A task of the family subclasses :class:`SpoutTask` and writes its reward, termination, sub-goal
and metrics in ``evaluate``; its config subclasses :class:`SpoutFamilyConfig`. Per-env state that
changes within an episode (transport's targets, music's notes) is advanced once per control
step: :meth:`SpoutTask.fresh_steps` tells which envs' evaluation is a new step (a partial reset
evaluates the other envs again at a step they already reported).
"""

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..sim import MPMSolver, SolverConfig
from ..sim.scenes import BODY_SHAPES, BalanceScene
from .base import FluidTask

#: env quality -> resolution factor of :class:`BalanceScene` (80 x 48 x 32 and 40 x 24 x 16 grids)
QUALITIES = {"paper": 1.0, "small": 0.5}
SPOUT_OBSERVATION_SCALE = 0.1  #: the spout's rates (m/s, rad/s) are observed x 0.1 (the code's)


@dataclass
class SpoutFamilyConfig:
    """What every task of the family sets (SI units; y is up)."""

    quality: str = "small"  #: "paper" (dx 0.02 m, 20 000-particle pool) or "small" (dx 0.04 m, 2 500)
    shape: str = "ball"  #: body shape, one of fsc_torchrl.sim.scenes.BODY_SHAPES
    n_bodies: int = 1  #: bodies (the first n_bodies of spawn)
    max_steps: int = 1000  #: episode length (control steps of 4 ms)
    spawn: tuple = ((0.75, 0.75, 0.32), (0.95, 0.73, 0.32))  #: m, body centres at reset (the first n_bodies)
    spawn_jitter: float = 0.02  #: m, uniform displacement of each spawn in x and z
    position_sharpness: float = 30.0  #: k_p (1/m^2) of exp(-k_p |p* - p|^2)
    velocity_sharpness: float = 1.0  #: k_v (s^2/m^2) of exp(-k_v |v|^2)
    bounds: tuple = ((0.6, 0.25, 0.12), (1.1, 0.85, 0.52))  #: m, box the body centres must stay in
    accel_scales: tuple = (1600.0, 400.0, 2000.0)  #: a0, a1 -> m/s^2 (x, z); a2 -> rad/s^2
    max_rates: tuple = (20.0, 5.0, 25.0)  #: |vx|, |vz| (m/s), |omega| (rad/s)
    spout_x_range: tuple = (0.55, 1.15)  #: m
    spout_z_range: tuple = (0.14, 0.50)  #: m
    angle_range: tuple = (1.0, 2.2)  #: rad, nozzle direction (cos a, sin a, 0)
    initial_outflux: float = 0.0  #: alpha at reset (the spout starts closed)
    ball_density: float = 4.0  #: kg/m^3 (fluid: 1.0)
    #: body-fluid coupling, see fsc_torchrl.sim.SolverConfig: "shared" (one grid) or "two_phase"
    #: (a grid per phase: the 3D flotation check's draft error at paper quality is 4.4% of the
    #: body's size against 10.8% for shared, but at small quality its jet does not hold the
    #: ball up; docs/validation/README.md)
    rigid_coupling: str = "shared"
    #: m, each spout's centre at reset, one entry per spout (4 action entries each); y is the floor's
    spout_starts: tuple = ((0.85, 0.08, 0.32),)

    def __post_init__(self):
        if self.quality not in QUALITIES:
            raise ValueError(f"unknown quality {self.quality!r}; valid: {sorted(QUALITIES)}")
        if self.shape not in BODY_SHAPES:
            raise ValueError(f"unknown shape {self.shape!r}; valid: {list(BODY_SHAPES)}")
        n_max = self._max_bodies()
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
            check_range(name, getattr(self, name))
        lo, hi = (np.asarray(b, dtype=np.float64) for b in self.bounds)
        if lo.shape != (3,) or hi.shape != (3,) or np.any(hi <= lo):
            raise ValueError(f"bounds must be ((x, y, z) lo, (x, y, z) hi) with lo < hi, got {self.bounds!r}")
        for name in ("spawn_jitter", "position_sharpness", "velocity_sharpness"):
            check_non_negative(name, getattr(self, name))
        if not 0.0 <= self.initial_outflux <= 1.0:
            raise ValueError(f"initial_outflux must be in [0, 1], got {self.initial_outflux!r}")
        starts = np.asarray(self.spout_starts, dtype=np.float64)
        if starts.ndim != 2 or starts.shape[1] != 3 or len(starts) < 1 or not np.all(np.isfinite(starts)):
            raise ValueError(f"spout_starts must be one or more (x, y, z) centres, got {self.spout_starts!r}")
        (xlo, xhi), (zlo, zhi) = self.spout_x_range, self.spout_z_range
        if np.any((starts[:, 0] < xlo) | (starts[:, 0] > xhi) | (starts[:, 2] < zlo) | (starts[:, 2] > zhi)):
            raise ValueError(f"spout_starts {self.spout_starts!r} lie outside spout_x_range {self.spout_x_range!r} "
                             f"or spout_z_range {self.spout_z_range!r}")

    def _max_bodies(self) -> int:
        return len(self.spawn)


def check_range(name: str, value) -> None:
    """ValueError unless ``value`` is a finite ``(lo, hi)`` with lo < hi."""
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (2,) or not np.all(np.isfinite(v)) or not v[0] < v[1]:
        raise ValueError(f"{name} must be (lo, hi) with lo < hi, got {value!r}")


def check_non_negative(name: str, value) -> None:
    """ValueError unless ``value`` is a finite number >= 0."""
    if not (np.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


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

    def advance(self, action: np.ndarray, cfg: "SpoutFamilyConfig", dt: float, substeps: int) -> None:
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


class SpoutTask(FluidTask):
    """A task of the 3D spout family (see the module docstring): the scene, the spouts (``spouts``,
    one :class:`SpoutKinematics` each over every env), the action mapping and what a task reads.

    Subclasses set ``observation_layout`` and write ``evaluate``; ``_scene_options`` adds
    :class:`BalanceScene` fields (music's keyboard) and ``_allocate_episode_state`` /
    ``on_reset`` extend the per-env state.
    """

    #: env quality -> resolution factor (80 x 48 x 32 / 40 x 24 x 16 grids)
    QUALITIES = QUALITIES
    config: SpoutFamilyConfig

    def __init__(self, config: SpoutFamilyConfig):
        self.config = config
        self.n_bodies = int(config.n_bodies)
        self.n_spouts = len(config.spout_starts)
        self.scene = BalanceScene(quality=QUALITIES[config.quality], body_shape=config.shape,
                                  body_centers=tuple(tuple(c) for c in config.spawn[:self.n_bodies]),
                                  spawn_jitter=float(config.spawn_jitter), ball_density=config.ball_density,
                                  initial_outflux=float(config.initial_outflux),
                                  spout_centers=tuple(tuple(float(x) for x in c) for c in config.spout_starts),
                                  **self._scene_options())
        self.max_steps = int(config.max_steps)
        self._spouts: Optional[list] = None  # one SpoutKinematics per spout, sized at the first reset
        self._counted = None  # [B] the last step each env has evaluated
        self._rngs = None  # [B] each env's generator (the env's own), for draws within an episode

    def _scene_options(self) -> dict:
        """Extra :class:`BalanceScene` fields of a task of the family (e.g. music's keyboard)."""
        return {}

    @property
    def action_dim(self) -> int:
        return 4 * self.n_spouts

    @property
    def observation_dim(self) -> int:
        return self.observation_layout.dim

    def build_scene(self, rng):
        return self.scene.build(rng)

    def solver_config(self) -> SolverConfig:
        return self.scene.solver_config(rigid_coupling=self.config.rigid_coupling)

    # -- per-env state ------------------------------------------------------------------------
    def _ensure_episode_state(self, num_envs: int) -> None:
        if self._spouts is None or len(self._spouts[0].angle) != num_envs:
            self._allocate_episode_state(num_envs)

    def _allocate_episode_state(self, num_envs: int) -> None:
        """Fresh per-env state (subclasses with more state extend this)."""
        s = self.scene
        self._spouts = [SpoutKinematics(num_envs, c, s.spout_angle, self.config.initial_outflux)
                        for c in s.spout_starts]
        self._counted = np.zeros(num_envs, dtype=np.int64)
        self._rngs = [None] * num_envs

    def on_reset(self, solver, env_ids, rngs):
        self._ensure_episode_state(solver.num_envs)
        for sp in self._spouts:
            sp.reset(env_ids)
        self._counted[env_ids] = 0
        for i, rng in zip(env_ids, rngs):
            self._rngs[i] = rng

    def fresh_steps(self, steps) -> np.ndarray:
        """``[B]`` bool: the envs whose evaluation at ``steps`` is a new control step; marks them
        counted (call once per ``evaluate``)."""
        steps = np.asarray(steps)
        fresh = steps > self._counted
        self._counted[fresh] = steps[fresh]
        return fresh

    @property
    def spouts(self) -> list:
        """The kinematics of every spout, each over every env (sized at the first reset or evaluation)."""
        if self._spouts is None:
            raise RuntimeError("the spout state is sized at the env's first reset")
        return self._spouts

    @property
    def spout(self) -> SpoutKinematics:
        """The first spout's kinematics (the only one of the balance and transport tasks)."""
        return self.spouts[0]

    # -- action -------------------------------------------------------------------------------
    def apply_action(self, solver: MPMSolver, action: np.ndarray) -> None:
        """Spout k reads ``action[:, 4k:4k + 4]``."""
        self._ensure_episode_state(solver.num_envs)
        s, b, n = self.scene, solver.num_envs, self.n_spouts
        for k, sp in enumerate(self._spouts):
            sp.advance(action[:, 4 * k:4 * k + 4], self.config, solver.config.dt, solver.config.substeps)
        stack = lambda f: np.stack([f(sp) for sp in self._spouts], axis=1).astype(np.float32)
        solver.set_spout_commands(stack(lambda sp: sp.center), stack(lambda sp: sp.direction),
                                  np.full((b, n), s.spout_speed, np.float32),
                                  stack(lambda sp: s.spout_radius * sp.outflux))

    # -- what the family's tasks read ----------------------------------------------------------
    @staticmethod
    def read_bodies(solver) -> tuple:
        """``(positions, velocities)`` ``[B, n, 3]`` float64 (m, m/s)."""
        bodies = solver.body_state()
        return bodies["position"].astype(np.float64), bodies["velocity"].astype(np.float64)

    def out_of_bounds(self, positions: np.ndarray) -> np.ndarray:
        """``[B, n]``: the body centres outside the box ``bounds``."""
        lo, hi = (np.asarray(x) for x in self.config.bounds)
        return np.any((positions < lo) | (positions > hi), axis=2)

    def spout_observation(self) -> np.ndarray:
        """``[B, 8 S]``: ``[cx, cy, cz, angle, 0.1 vx, 0.1 vz, 0.1 omega, alpha]`` of each spout."""
        k = SPOUT_OBSERVATION_SCALE
        return np.concatenate([np.concatenate([sp.center, sp.angle[:, None], k * sp.rates, sp.outflux[:, None]], axis=1)
                               for sp in self._spouts], axis=1)


__all__ = ["QUALITIES", "SPOUT_OBSERVATION_SCALE", "SpoutFamilyConfig", "SpoutKinematics", "SpoutTask",
           "check_non_negative", "check_range"]
