"""Squeeze benchmark (paper section 5.1): movable side walls squeeze a fluid tank so that
floating balls get over the posts of a net at the centre bottom and drop into it.

There is no reference code for this benchmark; every choice below is ours, made from the
paper's description ("a 2D tank with movable walls at the boundaries, enabling solid balls within
the fluid to enter a net located at the center bottom; balls can only enter from directly above
the net and can only enter but not exit; the net does not interact with the fluid but has
collision detection against the ball").

World: the scene is a :class:`~fsc_torchrl.sim.scenes.SqueezeScene`, in the scoop scene's
world (the unit square, lengths "m", gravity 60 m/s^2 down, fluid density 3.2 kg/m^2, bulk
modulus 1400 Pa m, control step 8 ms: quality 1 = 64^2 grid, dt 4e-4 s x 20 substeps; quality 2 =
128^2, dt 2e-4 s x 40). The tank floor is the domain's lower wall at y = 0.046875 (3 cells at
64^2; the boundary layer is ``3 * quality`` cells so the geometry is the same at every quality).

Mechanism ("squeeze"). The fluid fills the tank between the walls to ``fluid_depth`` (0.16)
above the floor when the walls are fully open (their reset position, at rest). The balls (5,
rigid, radius 0.022, density 1.2 < 3.2: they float) start at random non-overlapping positions
(at least ``ball_gap`` 0.01 apart, from the reset generator) with their centre on the surface
beside the net. The net's posts reach ``net_height`` (0.28 m, absolute y) - above the floating
balls at rest (surface 0.207), so a ball cannot drift in. Moving the walls inward narrows the
tank and raises the fluid (the area is conserved; fully squeezed, 0.88 -> 0.32 m wide, the
surface stands near 0.49) and the walls push the balls towards the centre, over the posts;
letting the walls out again lowers the surface and a ball over the net's opening sinks in
between the posts. Letting them out fast drags the balls sideways with the outflow, so the
agent has to squeeze fast and release slowly. Actions are wall *accelerations*, so it plans
wall trajectories.

Ball density: 1.2, not scoop's 1.8. The simulator has no solid-solid contact (two rigid balls
only interact through the shared grid, so they can overlap and then move together). Two
overlapping balls carry their combined mass on less area; at 1.8 such a pair is denser than the
fluid and sinks to the floor (we saw it happen within ~100 steps of wall motion), at 1.2 even a
fully overlapping pair (2.4) floats.

Walls. Left wall: ``WallParams(axis=0, side="lower")`` (solid for x < position), limits
``left_wall_limits`` (0.06, 0.34) in the double-wall variants; right wall ``side="upper"``,
limits ``right_wall_limits`` (0.66, 0.94). Both start at their outer limit with zero speed.
Fully squeezed, a wall is 0.028 from the outer face of its post, less than a ball diameter, so
a ball beside the net is pushed up and over. Action a_i in [-1, 1] -> acceleration
``accel_scale * a_i`` (30 m/s^2; positive = towards +x for both walls, so the right wall
squeezes with a < 0), speed clamped to ``max_speed`` (1.5 m/s): a wall crosses its 0.28 m range
in about 25 steps of a 300-step episode. A wall stops at its limits.

Net. Three static :class:`~fsc_torchrl.sim.Collider` boxes acting only on rigid bodies (the
fluid passes through): two posts ``net_thickness`` (0.012) wide from the floor to
``net_height`` either side of an interior ``net_width`` wide (0.24 double walls, room for the 5
balls side by side; 0.14 single wall) centred at x = 0.5, and a bottom plate on the floor.

"Enter only from above, never leave". A ball is *in the net* once its centre has been inside the
net's interior box (between the posts' inner faces, below their top, above the bottom plate).
The posts and floor block any other way in, so the centre can only get there from above. The
state is latched per env and ball (reset in ``on_reset``): a latched ball keeps counting even if
it later leaves physically (squeezing again raises the level inside the net too, since the net
lets the fluid through, so a ball can float back out over the posts). The paper's net simply
never releases a ball; we cannot build a one-way collider, so the latch implements that rule in
the task. ``observe_in_net=True`` appends the latched flags to the observation (off by default,
as in the paper's state).

Variants.

``squeeze_double_walls``: 2 walls, action ``[a_left, a_right]``, 300 steps.
``squeeze_single_wall``: the right wall removed (the domain's right wall closes the tank at
x = 0.953), a narrower net (interior 0.14, posts 0.418-0.430 and 0.570-0.582), left wall range
(0.06, 0.40) so that the surface can still rise over the posts (it rises less: the fluid spans
0.89 -> 0.55 m instead of 0.88 -> 0.32), action ``[a_left]``, 500 steps.
``squeeze_target_balls``: as double walls; 2 of the 5 balls are bad, redrawn every reset from the
env's generator; the observation carries c (c_i = 1 iff ball i is bad); reward #good - #bad in the
net; 300 steps.

Observation (blocks of :attr:`SqueezeTask.observation_layout`): ``walls``, the wall positions and
velocities ``[x_w, v_w]`` per wall (d; velocities unscaled, at most 1.5); ``ball_positions`` and
``ball_velocities`` (q, 0.1 x the velocities: scoop's scale, see
:mod:`fsc_torchrl.envs.ball_tasks`); then ``bad_balls`` (c, target variant) and ``in_net`` (the
latched flags, ``observe_in_net``). Reward per step: balls in the net (good minus bad in
the target variant). Metrics: ``balls_in_net`` (+ ``good_in_net``, ``bad_in_net``). Time limits
are truncations; nothing terminates an episode (but instability, by the env). No sub-goal region
(``subgoal_reward`` None: FEDG is for the 3D tasks).

A scripted baseline is :class:`fsc_torchrl.envs.heuristics.SqueezeHeuristic` (squeeze
fast, release slowly while a ball hangs over the opening).
"""

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..sim import MPMSolver, SolverConfig
from ..sim.scenes import SqueezeScene
from .ball_tasks import (BallTask, ObservationBlock, ObservationLayout, ball_blocks, ball_observation, check_n_bad,
                         simulation_factor)
from .base import TaskOutput


@dataclass
class SqueezeConfig:
    """Squeeze task parameters (units: the unit-square world; see the module docstring). The tank
    geometry is checked by the :class:`~fsc_torchrl.sim.scenes.SqueezeScene` it describes."""

    quality: str = "small"  #: "paper" (128^2 grid) or "small" (64^2)
    #: simulation resolution factor (1 = 64^2 grid; the boundary layer of 3 x factor cells must be
    #: whole); None: the quality's. The field stays on the quality's grid (resolution transfer)
    resolution: Optional[float] = None
    single_wall: bool = False  #: the single-wall variant (no right wall)
    target_balls: bool = False  #: the target-balls variant (bad balls, c in the observation)
    n_balls: int = 5  #: balls in the tank
    n_bad: int = 2  #: bad balls of the target variant
    max_steps: int = 300  #: episode length (steps of 8 ms)
    rigid_coupling: str = "shared"  #: ball-fluid coupling, see fsc_torchrl.sim.SolverConfig
    accel_scale: float = 30.0  #: m/s^2 of wall acceleration per unit action
    max_speed: float = 1.5  #: wall speed clamp (m/s)
    left_wall_limits: tuple = (0.06, 0.34)  #: x range of the left wall (m); it starts at lo
    right_wall_limits: tuple = (0.66, 0.94)  #: x range of the right wall (m); it starts at hi
    fluid_depth: float = 0.16  #: fluid depth above the floor with the walls open (m)
    base_fluid_particles: int = 2400  #: fluid particles at quality 1 (x quality^2; ~4 per cell)
    net_center: float = 0.5  #: x of the net's centre (m)
    net_width: float = 0.24  #: interior width of the net between its posts (m)
    net_height: float = 0.28  #: y of the posts' top (m, absolute; the floor is at 0.047)
    net_thickness: float = 0.012  #: thickness of the posts and of the bottom plate (m)
    ball_radius: float = 0.022  #: m
    ball_density: float = 1.2  #: kg/m^2 (fluid: 3.2; even two fully overlapping balls float)
    base_ball_particles: int = 50  #: particles per ball at quality 1 (x quality^2)
    ball_gap: float = 0.01  #: least clearance between balls, walls and posts at reset (m)
    observe_in_net: bool = False  #: append the latched in-net flags to the observation

    def __post_init__(self):
        simulation_factor(self.quality, self.resolution)
        if int(self.max_steps) != self.max_steps or self.max_steps < 1:
            raise ValueError(f"max_steps must be a positive integer, got {self.max_steps!r}")
        for name in ("accel_scale", "max_speed"):  # checked here: the scene calls max_speed wall_max_speed
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite positive number, got {v!r}")
        if self.target_balls and self.single_wall:
            raise ValueError("target_balls is defined on the double-wall tank; set single_wall=False")
        scene = self.scene()  # checks the geometry, naming the bad field
        self.left_wall_limits, self.right_wall_limits = scene.left_wall_limits, scene.right_wall_limits
        if self.target_balls:
            check_n_bad(self.n_bad, self.n_balls)

    def scene(self) -> SqueezeScene:
        """The tank these parameters describe, at the config's quality."""
        return SqueezeScene(
            quality=simulation_factor(self.quality, self.resolution), single_wall=self.single_wall,
            left_wall_limits=self.left_wall_limits, right_wall_limits=self.right_wall_limits,
            wall_max_speed=self.max_speed, fluid_depth=self.fluid_depth, base_fluid_particles=self.base_fluid_particles,
            net_center=self.net_center, net_width=self.net_width, net_height=self.net_height,
            net_thickness=self.net_thickness, n_balls=self.n_balls, ball_radius=self.ball_radius,
            ball_density=self.ball_density, base_ball_particles=self.base_ball_particles, ball_gap=self.ball_gap)


class SqueezeTask(BallTask):
    heuristic_name = "squeeze"  #: fsc_torchrl.envs.heuristics.SqueezeHeuristic

    def __init__(self, config: SqueezeConfig = SqueezeConfig()):
        self.config = config
        self.scene = config.scene()
        super().__init__(n_balls=self.scene.n_balls, n_bad=config.n_bad if config.target_balls else 0)
        self._observe_at_quality(config.quality, config.resolution)
        self.max_steps = int(config.max_steps)
        self.metric_keys = ("balls_in_net",) + (("good_in_net", "bad_in_net") if config.target_balls else ())
        self.observation_layout = ObservationLayout(
            [ObservationBlock("walls", 2 * self.scene.n_walls)] + ball_blocks(self.n_balls) + self._bad_ball_blocks()
            + ([ObservationBlock("in_net", self.n_balls)] if config.observe_in_net else []))
        self._in_net = None  # [B, n_balls] bool, latched

    # -- spaces ---------------------------------------------------------------------------------
    @property
    def action_dim(self) -> int:
        return self.scene.n_walls

    def solver_config(self) -> SolverConfig:
        return self.scene.solver_config(rigid_coupling=self.config.rigid_coupling)

    def build_scene(self, rng: np.random.Generator):
        return self.scene.build(rng)

    # -- per-episode state ----------------------------------------------------------------------
    def _allocate_episode_state(self, num_envs: int) -> None:
        super()._allocate_episode_state(num_envs)
        self._in_net = np.zeros((num_envs, self.n_balls), dtype=bool)

    def on_reset(self, solver, env_ids, rngs):
        super().on_reset(solver, env_ids, rngs)
        self._in_net[env_ids] = False

    @property
    def in_net(self) -> Optional[np.ndarray]:
        """``[B, n_balls]`` bool, a copy: the latched in-net flags (None before the first reset)."""
        return None if self._in_net is None else self._in_net.copy()

    # -- control --------------------------------------------------------------------------------
    def wall_commands(self, action) -> np.ndarray:
        """Actions ``[B, n_walls]`` in [-1, 1] -> wall accelerations (m/s^2, +x positive)."""
        a = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
        if a.ndim != 2 or a.shape[1] != self.action_dim:
            raise ValueError(f"action must have shape [num_envs, {self.action_dim}], got {a.shape}")
        return (self.config.accel_scale * a).astype(np.float32)

    def apply_action(self, solver, action):
        solver.set_wall_commands(self.wall_commands(action))

    def balls_inside_net(self, solver: MPMSolver) -> np.ndarray:
        """``[B, n_balls]`` bool: ball centre inside the net's interior box now."""
        lo, hi = self.scene.net_interior
        p = solver.body_state()["position"]
        return np.all((p >= np.asarray(lo)) & (p <= np.asarray(hi)), axis=-1)

    def evaluate(self, solver, steps) -> TaskOutput:
        cfg = self.config
        b = solver.num_envs
        self._ensure_episode_state(b)
        bodies, walls = solver.body_state(), solver.wall_state()
        self._in_net |= self.balls_inside_net(solver)
        inside = self._in_net
        n_in = inside.sum(1)
        metrics = {"balls_in_net": n_in}
        if cfg.target_balls:
            n_good, n_bad = (inside & ~self._bad).sum(1), (inside & self._bad).sum(1)
            reward = (n_good - n_bad).astype(np.float64)
            metrics.update(good_in_net=n_good, bad_in_net=n_bad)
        else:
            reward = n_in.astype(np.float64)
        parts = {"walls": np.stack([walls["position"], walls["velocity"]], axis=-1).reshape(b, -1),
                 **ball_observation(bodies, b), **self._bad_ball_parts()}
        if cfg.observe_in_net:
            parts["in_net"] = inside.astype(np.float32)
        return TaskOutput(observation=self.observation_layout.assemble(parts), reward=reward,
                          terminated=np.zeros(b, dtype=bool), metrics=metrics)
