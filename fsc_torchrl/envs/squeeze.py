"""Squeeze benchmark (paper section 5.1): movable side walls squeeze a fluid tank so that
floating balls get over the posts of a net at the centre bottom and drop into it.

There is no reference code for this benchmark; every choice below is ours, made from the
paper's description ("a 2D tank with movable walls at the boundaries, enabling solid balls within
the fluid to enter a net located at the center bottom; balls can only enter from directly above
the net and can only enter but not exit; the net does not interact with the fluid but has
collision detection against the ball").

World (units as :class:`~fsc_torchrl.sim.scenes.ScoopScene`: the unit-square world, lengths
"m", gravity 60 m/s^2 down, fluid density 3.2 kg/m^2, bulk modulus 1400 Pa m, control step 8 ms:
quality 1 = 64^2 grid, dt 4e-4 s x 20 substeps; quality 2 = 128^2, dt 2e-4 s x 40). The tank
floor is the domain's lower wall at y = 0.046875 (3 cells at 64^2; the boundary layer is
``3 * quality`` cells so the geometry is the same at every quality).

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

Observation: wall positions and velocities ``[x_w, v_w]`` per wall (d; velocities unscaled, at
most 1.5), ball positions and 0.1 x ball velocities (q; scoop's scale), then c (target variant)
and the in-net flags (``observe_in_net``). Reward per step: balls in the net (good minus bad in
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

from ..sim import Collider, Domain, MPMSolver, SceneBuilder, SolverConfig, WallParams
from ..sim.geometry import lattice
from ..sim.scenes import ScoopScene, ball_points, box_counts
from .base import FluidTask, TaskOutput

QUALITIES = {"paper": 2.0, "small": 1.0}  #: resolution factor of each env quality (128^2, 64^2)
FLOOR = 3.0 / 64.0  #: y of the tank floor (m): the domain's lower wall (3 cells at 64^2)
CEILING = 1.0 - FLOOR  #: the other walls' inner faces (m)
BASE_RES = 64  #: grid nodes per axis at quality 1


def _pair(name, value) -> tuple:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (lo, hi), got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"{name} must be finite with lo < hi, got {value!r}")
    return lo, hi


@dataclass
class SqueezeConfig:
    """Squeeze task parameters (units: the unit-square world; see the module docstring)."""

    quality: str = "small"  #: "paper" (128^2 grid) or "small" (64^2)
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
        if self.quality not in QUALITIES:
            raise ValueError(f"unknown quality {self.quality!r}; valid: {sorted(QUALITIES)}")
        for name in ("n_balls", "max_steps", "base_fluid_particles", "base_ball_particles"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.target_balls and not (int(self.n_bad) == self.n_bad and 0 < self.n_bad < self.n_balls):
            raise ValueError(f"n_bad must be an integer in 1..{self.n_balls - 1}, got {self.n_bad!r}")
        if self.target_balls and self.single_wall:
            raise ValueError("target_balls is defined on the double-wall tank; set single_wall=False")
        for name in ("accel_scale", "max_speed", "fluid_depth", "net_width", "net_thickness", "ball_radius",
                     "ball_density"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite positive number, got {v!r}")
        if not (isinstance(self.ball_gap, (int, float)) and self.ball_gap >= 0):
            raise ValueError(f"ball_gap must be >= 0, got {self.ball_gap!r}")
        self.left_wall_limits = _pair("left_wall_limits", self.left_wall_limits)
        self.right_wall_limits = _pair("right_wall_limits", self.right_wall_limits)
        lo, hi = self.net_lo, self.net_hi
        if not (self.left_wall_limits[0] >= FLOOR and hi < CEILING
                and (self.single_wall or self.right_wall_limits[1] <= CEILING)):
            raise ValueError(f"walls must lie inside the tank [{FLOOR}, {CEILING}]: left_wall_limits="
                             f"{self.left_wall_limits}, right_wall_limits={self.right_wall_limits}")
        if not self.left_wall_limits[1] < lo:
            raise ValueError(f"left_wall_limits {self.left_wall_limits} reach the net (outer face x = {lo:.4f})")
        if not self.single_wall and not self.right_wall_limits[0] > hi:
            raise ValueError(f"right_wall_limits {self.right_wall_limits} reach the net (outer face x = {hi:.4f})")
        if not FLOOR + self.net_thickness + 2 * self.ball_radius < self.net_height < CEILING:
            raise ValueError(f"net_height {self.net_height} must be above the bottom plate plus a ball diameter "
                             f"({FLOOR + self.net_thickness + 2 * self.ball_radius:.4f}) and below {CEILING}")
        if not 2 * self.ball_radius < self.net_width:
            raise ValueError(f"net_width {self.net_width} must exceed a ball diameter {2 * self.ball_radius}")
        if not FLOOR + self.fluid_depth < CEILING:
            raise ValueError(f"fluid_depth {self.fluid_depth} overfills the tank")

    # -- derived geometry (m) ------------------------------------------------------------------
    @property
    def net_lo(self) -> float:
        """x of the left post's outer face."""
        return self.net_center - self.net_width / 2 - self.net_thickness

    @property
    def net_hi(self) -> float:
        """x of the right post's outer face."""
        return self.net_center + self.net_width / 2 + self.net_thickness

    @property
    def net_interior(self) -> tuple:
        """``(lo, hi)`` of the net's interior box: a ball whose centre enters it is in the net."""
        return ((self.net_center - self.net_width / 2, FLOOR + self.net_thickness),
                (self.net_center + self.net_width / 2, self.net_height))

    @property
    def fluid_x(self) -> tuple:
        """x range of the fluid at reset (between the open walls)."""
        return self.left_wall_limits[0], (CEILING if self.single_wall else self.right_wall_limits[1])

    @property
    def n_walls(self) -> int:
        return 1 if self.single_wall else 2


class SqueezeTask(FluidTask):
    def __init__(self, config: SqueezeConfig = SqueezeConfig()):
        self.config = config
        self.quality = QUALITIES[config.quality]
        # the scoop scene's world: fluid, gravity, time stepping (see the module docstring)
        self.base = ScoopScene(quality=self.quality)
        self.res = int(round(BASE_RES * self.quality))
        self.domain = Domain((1.0, 1.0), dx=1.0 / self.res, boundary_cells=int(round(3 * self.quality)))
        self.n_balls = int(config.n_balls)
        self.max_steps = int(config.max_steps)
        self.metric_keys = ("balls_in_net",) + (("good_in_net", "bad_in_net") if config.target_balls else ())
        self.n_fluid = int(round(config.base_fluid_particles * self.quality**2))
        self.n_ball = int(round(config.base_ball_particles * self.quality**2))
        self._in_net = None  # [B, n_balls] bool, latched
        self._bad = None  # [B, n_balls] bool, target variant
        self._check_spawn_room()

    # -- spaces ---------------------------------------------------------------------------------
    @property
    def action_dim(self) -> int:
        return self.config.n_walls

    @property
    def observation_dim(self) -> int:
        cfg = self.config
        return 2 * cfg.n_walls + 4 * self.n_balls + (self.n_balls if cfg.target_balls else 0) \
            + (self.n_balls if cfg.observe_in_net else 0)

    def solver_config(self) -> SolverConfig:
        return self.base.solver_config(rigid_coupling=self.config.rigid_coupling)

    # -- scene ----------------------------------------------------------------------------------
    def _spawn_segments(self) -> list:
        """x intervals (m) where a ball centre may start: beside the net, inside the open walls."""
        cfg = self.config
        m = cfg.ball_radius + cfg.ball_gap
        x0, x1 = cfg.fluid_x
        return [(x0 + m, cfg.net_lo - m), (cfg.net_hi + m, x1 - m)]

    def _check_spawn_room(self) -> None:
        cfg = self.config
        pitch = 2 * cfg.ball_radius + cfg.ball_gap
        room = sum(max(int((hi - lo) // pitch) + 1, 0) for lo, hi in self._spawn_segments() if hi >= lo)
        if room < self.n_balls:
            raise ValueError(f"no room for {self.n_balls} balls of radius {cfg.ball_radius} beside the net "
                             f"(spawn segments {self._spawn_segments()})")

    def _ball_x(self, rng: np.random.Generator) -> np.ndarray:
        """Random non-overlapping ball centres (x, m): balls drawn uniformly over the spawn
        segments, rejected while closer than 2 r + gap (a fallback spreads them evenly)."""
        cfg = self.config
        segs = [(lo, hi) for lo, hi in self._spawn_segments() if hi >= lo]
        lengths = np.array([hi - lo for lo, hi in segs])
        pitch = 2 * cfg.ball_radius + cfg.ball_gap
        for _ in range(200):
            k = rng.choice(len(segs), size=self.n_balls, p=lengths / lengths.sum() if lengths.sum() > 0 else None)
            xs = np.array([rng.uniform(*segs[j]) for j in k])
            s = np.sort(xs)
            if np.all(np.diff(s) >= pitch):
                return xs
        # dense fallback: evenly spaced slots, randomly assigned
        slots = np.concatenate([lo + pitch * np.arange(int((hi - lo) // pitch) + 1) for lo, hi in segs])
        return rng.permutation(rng.choice(slots, size=self.n_balls, replace=False))

    def build_scene(self, rng: np.random.Generator):
        cfg = self.config
        sb = SceneBuilder(self.domain, self.base.fluid, rng=rng)
        x0, x1 = cfg.fluid_x
        lo, hi = (x0, FLOOR), (x1, FLOOR + cfg.fluid_depth)
        extent = np.subtract(hi, lo)
        pts = lattice(lo, hi, box_counts(extent, self.n_fluid), rng, jitter=1.0)
        sb.add_fluid(pts, spacing=math.sqrt(np.prod(extent) / len(pts)))
        y = FLOOR + cfg.fluid_depth  # balls start with their centre on the surface
        for x in self._ball_x(rng):
            bpts, spacing = ball_points(cfg.ball_radius, (float(x), y), self.n_ball, 2)
            sb.add_body(bpts, density=cfg.ball_density, spacing=spacing)
        sb.add_wall(WallParams(axis=0, side="lower", limits=cfg.left_wall_limits, max_speed=cfg.max_speed),
                    position=cfg.left_wall_limits[0])
        if not cfg.single_wall:
            sb.add_wall(WallParams(axis=0, side="upper", limits=cfg.right_wall_limits, max_speed=cfg.max_speed),
                        position=cfg.right_wall_limits[1])
        (ilo, _), (ihi, top) = cfg.net_interior
        t = cfg.net_thickness
        sb.add_collider(Collider((ilo - t, FLOOR), (ilo, top), materials=("rigid",)))  # left post
        sb.add_collider(Collider((ihi, FLOOR), (ihi + t, top), materials=("rigid",)))  # right post
        sb.add_collider(Collider((ilo, FLOOR), (ihi, FLOOR + t), materials=("rigid",)))  # bottom plate
        return sb.build()

    # -- per-episode state ----------------------------------------------------------------------
    def on_reset(self, solver, env_ids, rngs):
        b = solver.num_envs
        if self._in_net is None or len(self._in_net) != b:
            self._in_net = np.zeros((b, self.n_balls), dtype=bool)
            self._bad = np.zeros((b, self.n_balls), dtype=bool)
        self._in_net[env_ids] = False
        if self.config.target_balls:
            for i, rng in zip(env_ids, rngs):
                self._bad[i] = False
                self._bad[i, rng.choice(self.n_balls, self.config.n_bad, replace=False)] = True

    @property
    def bad_balls(self) -> Optional[np.ndarray]:
        """``[B, n_balls]`` bool: the bad balls of the target variant (None before the first
        reset or without targets), as :attr:`ScoopTask.bad_balls`."""
        return self._bad.copy() if self._bad is not None and self.config.target_balls else None

    @property
    def in_net(self) -> Optional[np.ndarray]:
        """``[B, n_balls]`` bool: the latched in-net flags."""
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
        lo, hi = self.config.net_interior
        p = solver.body_state()["position"]
        return np.all((p >= np.asarray(lo)) & (p <= np.asarray(hi)), axis=-1)

    def evaluate(self, solver, steps) -> TaskOutput:
        cfg = self.config
        b = solver.num_envs
        if self._in_net is None:
            self.on_reset(solver, np.arange(b), [np.random.default_rng(0)] * b)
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
        d = np.stack([walls["position"], walls["velocity"]], axis=-1).reshape(b, -1)
        parts = [d, bodies["position"].reshape(b, -1), 0.1 * bodies["velocity"].reshape(b, -1)]
        if cfg.target_balls:
            parts.append(self._bad.astype(np.float32))
        if cfg.observe_in_net:
            parts.append(inside.astype(np.float32))
        return TaskOutput(observation=np.concatenate(parts, axis=1).astype(np.float32), reward=reward,
                          terminated=np.zeros(b, dtype=bool), metrics=metrics)
