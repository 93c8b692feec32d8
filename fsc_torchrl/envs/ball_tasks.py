"""What the 2D ball tasks (scoop, squeeze) share: env qualities, the ball observation, the bad
balls of the target variants, and observation vectors declared as named blocks.

Qualities. An env quality names a resolution factor of the scene spec
(:mod:`fsc_torchrl.sim.scenes`): ``"small"`` = 1 (64^2 grid, CPU training and tests),
``"paper"`` = 2 (128^2, the paper's resolution). Each task class names its qualities
(``QUALITIES``), which :func:`fsc_torchrl.features.pretrained.qualities` reads.

Balls in the observation. Ball state q is the ball centres (m) then ``BALL_VELOCITY_SCALE`` x
the ball velocities (m/s), both ``[x0, y0, x1, y1, ...]``.

Bad balls (target variants). ``n_bad`` of the ``n_balls`` are bad, redrawn every reset from the
env's generator (one ``rng.choice`` per env after its scene is drawn); the observation carries c
(c_i = 1 iff ball i is bad). :attr:`BallTask.bad_balls` returns a copy (None without targets).

Per-env state (the bad balls, squeeze's in-net latch) is sized on first use, the one lazy set-up:
a task is made before the env that fixes its batch size. Before an env's first reset its balls
are all good (and none is in the net).
"""

import math
from dataclasses import dataclass
from typing import Dict, Mapping, Optional, Sequence

import numpy as np

from .base import FluidTask

#: env quality -> resolution factor of the scene spec (128^2 and 64^2 grids)
QUALITIES = {"paper": 2.0, "small": 1.0}

#: observation units per m/s of ball velocity: the authors' scoop code observes 0.1 v, which brings
#: ball speeds (up to the 10 m/s grid clamp) to the order of the positions in the unit square.
#: A Python float on purpose: times a float32 array it stays float32, as the tasks always computed it.
BALL_VELOCITY_SCALE = 0.1


def quality_factor(quality: str) -> float:
    """The resolution factor of env ``quality``; ValueError listing the valid ones otherwise."""
    if quality not in QUALITIES:
        raise ValueError(f"unknown quality {quality!r}; valid: {sorted(QUALITIES)}")
    return QUALITIES[quality]


def simulation_factor(quality: str, resolution: Optional[float]) -> float:
    """The scene's resolution factor: ``resolution`` where set (1 = a 64^2 grid, 2 = the paper's
    128^2, any factor the scene's integer counts allow), else the quality's.

    Resolution transfer (paper Fig. 9): ``quality`` names the observation (the sampled velocity
    field stays on the quality's grid, :meth:`BallTask.sample_res`) and ``resolution`` the
    simulation, so a controller trained at one resolution reads the same field at every other."""
    factor = quality_factor(quality)
    if resolution is None:
        return factor
    if isinstance(resolution, bool) or not isinstance(resolution, (int, float)) or not (
            math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution must be a positive number (1 = a 64^2 grid), got {resolution!r}")
    return float(resolution)


def check_n_bad(n_bad, n_balls: int) -> None:
    """ValueError unless ``n_bad`` is an integer in 1..n_balls-1 (a target variant needs both kinds)."""
    if not (int(n_bad) == n_bad and 0 < n_bad < n_balls):
        raise ValueError(f"n_bad must be an integer in 1..{n_balls - 1}, got {n_bad!r}")


def draw_bad_balls(rng: np.random.Generator, n_balls: int, n_bad: int) -> np.ndarray:
    """``[n_balls]`` bool with ``n_bad`` True at random (one ``rng.choice`` draw)."""
    bad = np.zeros(n_balls, dtype=bool)
    bad[rng.choice(n_balls, n_bad, replace=False)] = True
    return bad


# -- observation layout -----------------------------------------------------------------------------


@dataclass(frozen=True)
class ObservationBlock:
    """A named run of ``width`` columns of the observation vector."""

    name: str
    width: int


class ObservationLayout:
    """The observation vector as an ordered list of blocks: its width and the concatenation that
    builds it come from the same list, so they cannot disagree."""

    def __init__(self, blocks: Sequence[ObservationBlock]):
        self.blocks = tuple(blocks)
        names = [b.name for b in self.blocks]
        if len(set(names)) != len(names):
            raise ValueError(f"observation block names repeat: {names}")
        for b in self.blocks:
            if int(b.width) != b.width or b.width < 1:
                raise ValueError(f"observation block {b.name!r} needs a positive integer width, got {b.width!r}")

    @property
    def names(self) -> tuple:
        return tuple(b.name for b in self.blocks)

    @property
    def dim(self) -> int:
        return sum(b.width for b in self.blocks)

    def slice(self, name: str) -> slice:
        """The columns of block ``name``."""
        start = 0
        for b in self.blocks:
            if b.name == name:
                return slice(start, start + b.width)
            start += b.width
        raise KeyError(f"no observation block {name!r}; blocks: {list(self.names)}")

    def assemble(self, parts: Mapping[str, np.ndarray]) -> np.ndarray:
        """``[B, dim]`` float32: the blocks' ``[B, width]`` arrays ``parts`` side by side, in order."""
        if set(parts) != set(self.names):
            raise ValueError(f"observation parts {sorted(parts)} do not match the blocks {list(self.names)}")
        columns = []
        for b in self.blocks:
            x = np.asarray(parts[b.name])
            if x.ndim != 2 or x.shape[1] != b.width:
                raise ValueError(f"observation block {b.name!r} has shape {x.shape}, expected [B, {b.width}]")
            columns.append(x)
        return np.concatenate(columns, axis=1).astype(np.float32)

    def __repr__(self) -> str:
        return "ObservationLayout(" + ", ".join(f"{b.name}={b.width}" for b in self.blocks) + ")"


def ball_blocks(n_balls: int) -> list:
    """The blocks of the ball state q: centres, then scaled velocities."""
    return [ObservationBlock("ball_positions", 2 * n_balls), ObservationBlock("ball_velocities", 2 * n_balls)]


def ball_observation(bodies: Mapping[str, np.ndarray], num_envs: int) -> Dict[str, np.ndarray]:
    """The :func:`ball_blocks` parts from the solver's ``body_state()``."""
    return {"ball_positions": bodies["position"].reshape(num_envs, -1),
            "ball_velocities": BALL_VELOCITY_SCALE * bodies["velocity"].reshape(num_envs, -1)}


# -- the task base ----------------------------------------------------------------------------------


class BallTask(FluidTask):
    """A 2D ball task: ``n_balls`` rigid balls, ``n_bad`` of them bad (0: no target variant).

    Subclasses set ``observation_layout`` (an :class:`ObservationLayout`) and may name their
    scripted baseline in ``heuristic_name`` (a key of
    :data:`fsc_torchrl.envs.heuristics.HEURISTICS`).
    """

    #: env quality -> resolution factor (see the module docstring)
    QUALITIES: Mapping[str, float] = QUALITIES
    observation_layout: ObservationLayout

    def __init__(self, n_balls: int, n_bad: int = 0):
        self.n_balls = int(n_balls)
        self.n_bad = int(n_bad)
        self._bad = None  # [B, n_balls] bool, sized on first use
        self._field_res = None  # the observation grid where it differs from the simulation's

    def _observe_at_quality(self, quality: str, resolution: Optional[float]) -> None:
        """With ``resolution`` set, sample the velocity field on the grid of ``quality`` (the
        scene's ``with_quality``), whatever the simulation grid."""
        if resolution is not None:
            self._field_res = (self.scene.with_quality(quality_factor(quality)).res,) * self.scene.dim

    @property
    def sample_res(self) -> Optional[tuple]:
        return self._field_res

    @property
    def target_balls(self) -> bool:
        return self.n_bad > 0

    @property
    def observation_dim(self) -> int:
        return self.observation_layout.dim

    # -- per-env state ----------------------------------------------------------------------------
    def _ensure_episode_state(self, num_envs: int) -> None:
        """Size the per-env state for ``num_envs`` envs (fresh: no ball bad)."""
        if self._bad is None or len(self._bad) != num_envs:
            self._allocate_episode_state(num_envs)

    def _allocate_episode_state(self, num_envs: int) -> None:
        """Fresh per-env state; subclasses with more state extend this."""
        self._bad = np.zeros((num_envs, self.n_balls), dtype=bool)

    def on_reset(self, solver, env_ids, rngs):
        self._ensure_episode_state(solver.num_envs)
        if self.target_balls:
            for i, rng in zip(env_ids, rngs):
                self._bad[i] = draw_bad_balls(rng, self.n_balls, self.n_bad)

    @property
    def bad_balls(self) -> Optional[np.ndarray]:
        """``[B, n_balls]`` bool, a copy: the bad balls of the target variant (None without targets
        or before the first reset or evaluation)."""
        return self._bad.copy() if self.target_balls and self._bad is not None else None

    def _bad_ball_parts(self) -> Dict[str, np.ndarray]:
        """The ``bad_balls`` observation part (c) of the target variant, else nothing."""
        return {"bad_balls": self._bad.astype(np.float32)} if self.target_balls else {}

    def _bad_ball_blocks(self) -> list:
        return [ObservationBlock("bad_balls", self.n_balls)] if self.target_balls else []


__all__ = ["BALL_VELOCITY_SCALE", "BallTask", "ObservationBlock", "ObservationLayout", "QUALITIES", "ball_blocks",
           "ball_observation", "check_n_bad", "draw_bad_balls", "quality_factor", "simulation_factor"]
