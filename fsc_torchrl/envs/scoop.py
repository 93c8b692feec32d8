"""Scoop benchmark (paper section 5.2): a kinematic spoon scoops balls out of a fluid tank.

``scoop_balls``: 5 rigid balls; reward (paper Eq. 5)

    r = w1 f(x* - x_s) + I(#in >= 2) [w2 f(v_s) + w3 f(theta_s)],   f(.) = #in^2 exp(-|.|^2)

with w = (2, 0.25, 0.25), x_s the spoon centre, x* = (0.4, 0.8) its target, v_s its velocity
and theta_s its angle; ``#in`` counts balls whose centre lies in the spoon's cavity.

``scoop_target_balls``: 8 balls, 6 of them bad (redrawn every reset); the observation carries
the binary vector c (c_i = 1 iff ball i is bad) and f(.) = (w+ #in+ - w- #in-) exp(-|.|^2) with
w+ = 1, w- = 0.4; the gate stays ``#in >= 2`` over all balls in the spoon. **Success** (the
paper's Suc. Rate, undefined in the authors' code): both good balls and no bad ball in the spoon.
The per-step ``success`` metric says whether that holds now; evaluation reads it at the
episode's last step.

Differences from the authors' code (reference notes A.2-A.6), following the paper: counts
squared and exp(-|.|^2) with squared norms (the code: count^1.5, unsquared distance, |theta|, a
0.5 factor on |v|^2 and an extra region gate cx < 0.6, cy > 0.5); balls are rigid by shape
matching (the code's balls are soft, ``rigid_balls=False`` gives elastic balls); ball masses are
density x area (the code's fixed particle volume made them ~2.5x heavier, so they sank; here
balls of density 1.8 float on fluid of 3.2, "balls floating in a tank"); every random draw is
seeded. Observation (blocks of :attr:`ScoopTask.observation_layout`): ``ball_positions``,
``ball_velocities`` (0.1 x, :data:`~fsc_torchrl.envs.ball_tasks.BALL_VELOCITY_SCALE`), ``spoon``
``[cx, cy, 0.1 angle, 0.1 vx, 0.1 vy, 0.1 omega]`` (the code's scales), then ``bad_balls`` (c) for
the target variant. Episodes: 150 steps, time limit = truncation. Both variants share scoop
balls' scene (spoon, fluid, densities); the target variant starts the fluid at rest, as the
authors' scoop-good-balls code does (A.3): in a tank sloshing at up to 2 m/s the balls are
carried about almost like tracers, and picking out the good ones becomes a matter of luck. The
bad balls are drawn as in every ball task (:mod:`fsc_torchrl.envs.ball_tasks`).

Scripted baselines: :class:`fsc_torchrl.envs.heuristics.ScoopHeuristic` and, for target balls,
:class:`~fsc_torchrl.envs.heuristics.ScoopTargetHeuristic` (see ``ScoopTask.heuristic_name``).
"""

from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from ..sim import ElasticMaterial, MPMSolver, SolverConfig
from ..sim.scenes import ScoopScene
from .ball_tasks import BallTask, ObservationBlock, ObservationLayout, ball_blocks, ball_observation, check_n_bad, \
    simulation_factor
from .base import TaskOutput

TARGET_BALL_CENTERS = tuple((0.15 + 0.1 * k, 0.35) for k in range(8))  #: m, reference A.3
SPOON_OBSERVATION_SCALE = 0.1  #: the spoon's angle (rad) and velocities (m/s, rad/s) are observed x 0.1 (the code's)


@dataclass
class ScoopConfig:
    """Scoop task parameters (units: the scene's unit-square world)."""

    quality: str = "small"  #: "paper" (128^2 grid, 24 000 fluid particles) or "small" (64^2)
    #: simulation resolution factor (1 = 64^2 grid); None: the quality's. The field stays on the
    #: quality's grid (resolution transfer, paper Fig. 9)
    resolution: Optional[float] = None
    target_balls: bool = False  #: the scoop-target-balls variant
    n_bad: int = 6  #: bad balls of the target variant (of 8)
    max_steps: int = 150  #: episode length (steps of 8 ms)
    rigid_coupling: str = "shared"  #: ball-fluid coupling, see fsc_torchrl.sim.SolverConfig
    goal: tuple = (0.4, 0.8)  #: target spoon centre x* (m)
    weights: tuple = (2.0, 0.25, 0.25)  #: w1 (position), w2 (velocity), w3 (angle)
    weight_good: float = 1.0  #: w+ (target variant)
    weight_bad: float = 0.4  #: w- (target variant)
    min_balls_for_rest: int = 2  #: the gate I(#in >= 2) of the velocity and angle terms
    rigid_balls: bool = True  #: shape-matched balls; False: soft elastic balls (as the authors)
    ball_density: float = 1.8  #: kg/m^2
    soft_ball_youngs_modulus: float = 1400.0  #: Pa m, for rigid_balls=False
    #: each of the two fluid slabs starts moving horizontally at U[-slab_speed, slab_speed] (m/s);
    #: None: as in the reference, 2.0 for scoop balls and 0.0 (fluid at rest) for target balls
    slab_speed: Optional[float] = None

    def __post_init__(self):
        simulation_factor(self.quality, self.resolution)
        if self.target_balls:
            check_n_bad(self.n_bad, len(TARGET_BALL_CENTERS))
        if int(self.max_steps) != self.max_steps or self.max_steps < 1:
            raise ValueError(f"max_steps must be a positive integer, got {self.max_steps!r}")
        if self.slab_speed is None:
            self.slab_speed = 0.0 if self.target_balls else 2.0
        if not (np.isfinite(self.slab_speed) and self.slab_speed >= 0):
            raise ValueError(f"slab_speed must be >= 0 (m/s), got {self.slab_speed!r}")


class ScoopTask(BallTask):
    def __init__(self, config: ScoopConfig = ScoopConfig()):
        self.config = config
        soft = None if config.rigid_balls else ElasticMaterial(
            density=config.ball_density, youngs_modulus=config.soft_ball_youngs_modulus, poisson_ratio=0.2)
        scene = ScoopScene(quality=simulation_factor(config.quality, config.resolution), ball_density=config.ball_density,
                           soft_balls=soft,
                           slab_speed=float(config.slab_speed))
        if config.target_balls:
            scene = replace(scene, ball_centers=TARGET_BALL_CENTERS)
        self.scene = scene
        super().__init__(n_balls=len(scene.ball_centers), n_bad=config.n_bad if config.target_balls else 0)
        self._observe_at_quality(config.quality, config.resolution)
        self.max_steps = int(config.max_steps)
        self.metric_keys = ("balls_in_spoon",) + (("good_in_spoon", "bad_in_spoon", "success")
                                                  if config.target_balls else ())
        self.observation_layout = ObservationLayout(
            ball_blocks(self.n_balls) + [ObservationBlock("spoon", 6)] + self._bad_ball_blocks())

    @property
    def heuristic_name(self) -> str:
        """fsc_torchrl.envs.heuristics: ScoopTargetHeuristic for the target variant, else ScoopHeuristic."""
        return "scoop_target" if self.config.target_balls else "scoop"

    @property
    def action_dim(self) -> int:
        return 3

    def build_scene(self, rng):
        return self.scene.build(rng)

    def solver_config(self) -> SolverConfig:
        return self.scene.solver_config(rigid_coupling=self.config.rigid_coupling)

    def apply_action(self, solver, action):
        solver.set_driver_commands(*self.scene.driver_commands(action))

    def balls_in_spoon(self, solver: MPMSolver, bodies=None, spoon=None) -> np.ndarray:
        """``[B, n_balls]`` bool: ball centre inside the spoon's (open-topped) cavity.
        ``bodies``/``spoon``: the solver's body and driver state if already read."""
        balls = (bodies or solver.body_state())["position"]  # [B, n, 2]
        spoon = spoon or solver.driver_state()
        c, rot = spoon["center"][:, 0], spoon["rotation"][:, 0]  # [B, 2], [B, 2, 2]
        local = np.einsum("bji,bnj->bni", rot, balls - c[:, None, :])  # R^T (p - c)
        lo, hi = self.scene.spoon.cavity
        return np.all((local >= np.asarray(lo)) & (local <= np.asarray(hi)), axis=-1)

    def evaluate(self, solver, steps) -> TaskOutput:
        cfg = self.config
        self._ensure_episode_state(solver.num_envs)
        bodies, spoon = solver.body_state(), solver.driver_state()
        inside = self.balls_in_spoon(solver, bodies, spoon)
        center, vel = spoon["center"][:, 0], spoon["velocity"][:, 0]
        angle, omega = spoon["angle"][:, 0], spoon["angular_velocity"][:, 0, 0]
        if cfg.target_balls:
            bad = self._bad
            n_good = (inside & ~bad).sum(1)
            n_bad = (inside & bad).sum(1)
            amount = cfg.weight_good * n_good - cfg.weight_bad * n_bad
        else:
            amount = inside.sum(1).astype(np.float64) ** 2
        n_in = inside.sum(1)
        w1, w2, w3 = cfg.weights
        reward = w1 * amount * np.exp(-np.sum((np.asarray(cfg.goal) - center) ** 2, axis=1))
        rest = w2 * amount * np.exp(-np.sum(vel**2, axis=1)) + w3 * amount * np.exp(-angle**2)
        reward = reward + np.where(n_in >= cfg.min_balls_for_rest, rest, 0.0)
        k = SPOON_OBSERVATION_SCALE
        spoon_obs = np.stack([center[:, 0], center[:, 1], k * angle, k * vel[:, 0], k * vel[:, 1], k * omega], axis=1)
        parts = {**ball_observation(bodies, solver.num_envs), "spoon": spoon_obs, **self._bad_ball_parts()}
        metrics = {"balls_in_spoon": n_in}
        if cfg.target_balls:
            n_good_total = self.n_balls - cfg.n_bad
            metrics.update(good_in_spoon=n_good, bad_in_spoon=n_bad,
                           success=(n_good == n_good_total) & (n_bad == 0))
        return TaskOutput(observation=self.observation_layout.assemble(parts), reward=reward,
                          terminated=np.zeros(solver.num_envs, dtype=bool), metrics=metrics)
