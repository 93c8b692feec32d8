"""The batched TorchRL environment shared by every task.

A :class:`FluidTask` says what a benchmark is (scene, action mapping, observation, reward,
termination, metrics, sub-goal) in NumPy over all envs at once; :class:`FluidSolidEnv` turns it
into a TorchRL :class:`~torchrl.envs.EnvBase` with ``batch_size=[num_envs]`` over one batched
:class:`~fsc_torchrl.sim.MPMSolver`.

TensorDict keys (each ``[num_envs, ...]``):

``observation``
    the task's state vector (driver state d, solid state q, and task flags such as the bad-ball
    vector c), float32.
``fluid_velocity``
    the fluid velocity field ``[dim, *grid]`` (channels first, axes x, y(, z)), for the feature
    encoder.
``subgoal_reward``
    r_Omega(s) of the task's sub-goal region (FEDG); 0 where a task defines none.
``metrics``
    per-step task metrics (e.g. ``balls_in_net``, ``success``, ``unstable``), float32 ``[1]`` each.
``reward``, ``done``, ``terminated``, ``truncated``
    time limits are truncations, never terminations. An env whose simulation blew up is
    terminated with reward 0 and ``metrics.unstable = 1`` (the collector then resets it).
"""

import abc
from dataclasses import dataclass
from typing import Dict, Mapping, Optional, Sequence

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from .. import keys
from ..sim import MPMSolver, SceneLayout, SolverConfig
from ..sim.solver_pool import acquire_solver


@dataclass
class TaskOutput:
    """What a task reports after a step or reset, NumPy arrays over all envs."""

    observation: np.ndarray  #: [B, obs_dim]
    reward: np.ndarray  #: [B]
    terminated: np.ndarray  #: [B] bool
    metrics: Dict[str, np.ndarray]  #: name -> [B]
    subgoal_reward: Optional[np.ndarray] = None  #: [B]; None: the task defines no sub-goal


class FluidTask(abc.ABC):
    """One benchmark task over a batched solver. Subclasses are small: they build the scene and
    read the solver's body/driver/wall state; all arrays cover every env at once."""

    #: steps after which an episode is truncated
    max_steps: int
    #: names of the per-step metrics, in the order reported
    metric_keys: Sequence[str] = ()
    #: env quality (the ``quality`` option) -> resolution factor of the task's scene; each family
    #: sets its own (:func:`fsc_torchrl.features.pretrained.qualities` reads them)
    QUALITIES: Mapping[str, float] = {}
    #: the key of the task's scripted baseline in :data:`fsc_torchrl.envs.heuristics.HEURISTICS`
    #: (None: it has none)
    heuristic_name: Optional[str] = None
    #: whether the task has a sub-goal region Omega (FEDG): its :meth:`evaluate` then returns
    #: ``subgoal_reward``; without one the env's ``subgoal_reward`` is 0 and fedg=on is refused
    defines_subgoal: bool = False
    #: Omega is ``|subgoal_reward| > subgoal_atol`` (FEDG's default threshold; a task whose guide
    #: reward is dense outside Omega, as music's, sets its own)
    subgoal_atol: float = 0.0

    @property
    @abc.abstractmethod
    def action_dim(self) -> int: ...

    @property
    @abc.abstractmethod
    def observation_dim(self) -> int: ...

    @abc.abstractmethod
    def build_scene(self, rng: np.random.Generator) -> tuple:
        """``(layout, state)``: a random initial state (same layout for every draw)."""

    @abc.abstractmethod
    def solver_config(self) -> SolverConfig: ...

    @property
    def sample_res(self) -> Optional[tuple]:
        """Observation grid of ``fluid_velocity`` (None: the simulation grid)."""
        return None

    def on_reset(self, solver: MPMSolver, env_ids: np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """Per-env task state to redraw after the solver reset ``env_ids`` (e.g. bad balls)."""

    @abc.abstractmethod
    def apply_action(self, solver: MPMSolver, action: np.ndarray) -> None:
        """Send ``action`` ``[B, action_dim]`` (already in [-1, 1]) to the solver as commands."""

    @abc.abstractmethod
    def evaluate(self, solver: MPMSolver, steps: np.ndarray) -> TaskOutput:
        """Observation, reward, termination and metrics of every env after a step (or reset)."""

    def decorate_frames(self, frames: np.ndarray, domain_size: Sequence[float]) -> np.ndarray:
        """Task marks drawn over the solver's frames ``[B, H, W, 3]`` uint8 (x right, y up over
        ``domain_size`` m), e.g. music's target keys; default: none."""
        return frames


def field_shape(task: FluidTask, layout: SceneLayout) -> tuple:
    """``(dim, *grid)`` of the task's ``fluid_velocity`` (its ``sample_res``, else the simulation grid)."""
    res = tuple(task.sample_res) if task.sample_res is not None else tuple(layout.domain.res)
    return (layout.domain.dim,) + res


def task_specs(task: FluidTask, layout: SceneLayout, batch_size=(), device="cpu") -> Dict[str, Composite]:
    """The specs of a :class:`FluidSolidEnv` over ``task`` (``observation``, ``action``, ``reward``,
    ``done``) for ``batch_size``: the env's own specs, and with ``batch_size=()`` the unbatched
    ones a run's networks are built from without a simulator."""
    b = tuple(batch_size)
    scalar = lambda: Unbounded(shape=(*b, 1), dtype=torch.float32, device=device)
    observation = Composite(
        {
            keys.OBSERVATION: Unbounded(shape=(*b, task.observation_dim), dtype=torch.float32, device=device),
            keys.FLUID_VELOCITY: Unbounded(shape=(*b, *field_shape(task, layout)), dtype=torch.float32,
                                           device=device),
            keys.SUBGOAL_REWARD: scalar(),
            keys.METRICS: Composite({k: scalar() for k in (keys.UNSTABLE,) + tuple(task.metric_keys)}, shape=b,
                                    device=device),
        },
        shape=b, device=device,
    )
    flag = lambda: Categorical(2, shape=(*b, 1), dtype=torch.bool, device=device)
    return {
        "observation": observation,
        "action": Bounded(low=-1.0, high=1.0, shape=(*b, task.action_dim), dtype=torch.float32, device=device),
        "reward": Unbounded(shape=(*b, 1), dtype=torch.float32, device=device),
        "done": Composite(done=flag(), terminated=flag(), truncated=flag(), shape=b, device=device),
    }


class FluidSolidEnv(EnvBase):
    """Batched TorchRL env over one :class:`FluidTask`.

    Parameters
    ----------
    task:
        The task.
    num_envs:
        Envs simulated together (``batch_size=[num_envs]``).
    device:
        Device of the returned tensors (the simulation runs on Taichi's backend).
    seed:
        Seed of every random draw (initial states, task randomisation); None draws one.
    """

    _batch_locked = True

    def __init__(self, task: FluidTask, num_envs: int = 1, device="cpu", seed: Optional[int] = None):
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        super().__init__(device=device, batch_size=torch.Size([int(num_envs)]))
        self.task = task
        self.num_envs = int(num_envs)
        self._seed_envs(seed)
        layout, _ = task.build_scene(np.random.default_rng(0))
        self.layout: SceneLayout = layout
        # a solver of the same scene that nobody holds any more, or a new one (compiles)
        self.solver = acquire_solver(layout, task.solver_config(), self.num_envs, sample_res=task.sample_res)
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._field = torch.zeros(self.solver.sampler.shape, dtype=torch.float32)
        promised = (self.num_envs, *field_shape(task, layout))  # what task_specs declares
        if tuple(self._field.shape) != promised:
            raise RuntimeError(f"the solver samples fields of shape {tuple(self._field.shape)}, the task's "
                               f"specs promise {promised}")
        self._make_spec()

    # -- specs --------------------------------------------------------------------------------
    def _make_spec(self) -> None:
        specs = task_specs(self.task, self.layout, self.batch_size, self.device)
        self.observation_spec = specs["observation"]
        self.action_spec = specs["action"]
        self.reward_spec = specs["reward"]
        self.done_spec = specs["done"]

    # -- seeding ------------------------------------------------------------------------------
    def _seed_envs(self, seed: Optional[int]) -> None:
        root = np.random.SeedSequence(seed)
        self._rngs = [np.random.default_rng(s) for s in root.spawn(self.num_envs)]

    def _set_seed(self, seed: Optional[int]):
        self._seed_envs(seed)

    # -- reset / step -------------------------------------------------------------------------
    def _reset(self, tensordict: Optional[TensorDictBase] = None, **kwargs) -> TensorDictBase:
        if tensordict is not None and "_reset" in tensordict.keys():
            ids = np.flatnonzero(tensordict.get("_reset").reshape(self.num_envs).cpu().numpy())
        else:
            ids = np.arange(self.num_envs)
        if len(ids):
            states = [self.task.build_scene(self._rngs[i])[1] for i in ids]
            self.solver.reset(states, ids)
            self.task.on_reset(self.solver, ids, [self._rngs[i] for i in ids])
            self._steps[ids] = 0
        out = self.task.evaluate(self.solver, self._steps)
        flags = torch.zeros((self.num_envs, 1), dtype=torch.bool, device=self.device)
        td = self._observation_td(out)
        td.update({"done": flags, "terminated": flags.clone(), "truncated": flags.clone()})
        return td

    def _check_action(self, action: torch.Tensor) -> np.ndarray:
        expected = (self.num_envs, self.task.action_dim)
        if tuple(action.shape) != expected:
            raise ValueError(f"action must have shape {expected}, got {tuple(action.shape)}")
        a = action.detach().to("cpu", torch.float32).numpy()
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            raise ValueError(f"non-finite action for envs {np.flatnonzero(bad).tolist()}: {a[bad].tolist()}")
        # actions outside [-1, 1] are clipped (the action spec's bounds), as spec.project would
        return np.clip(a, -1.0, 1.0)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        with torch.no_grad():
            action = self._check_action(tensordict.get("action"))
            self.task.apply_action(self.solver, action)
            self.solver.step()
            self._steps += 1
            out = self.task.evaluate(self.solver, self._steps)
            unstable = self.solver.unstable
            terminated = np.asarray(out.terminated, dtype=bool) | unstable
            truncated = (self._steps >= self.task.max_steps) & ~terminated
            reward = np.where(unstable, 0.0, out.reward).astype(np.float32)
            td = self._observation_td(out)
            td.update({
                "reward": torch.as_tensor(reward, device=self.device).reshape(self.num_envs, 1),
                "terminated": torch.as_tensor(terminated, device=self.device).reshape(self.num_envs, 1),
                "truncated": torch.as_tensor(truncated, device=self.device).reshape(self.num_envs, 1),
                "done": torch.as_tensor(terminated | truncated, device=self.device).reshape(self.num_envs, 1),
            })
            return td

    def _observation_td(self, out: TaskOutput) -> TensorDict:
        self.solver.velocity_field(self._field.numpy())
        as_col = lambda x: torch.as_tensor(np.asarray(x, dtype=np.float32), device=self.device).reshape(
            self.num_envs, 1)
        metrics = {keys.UNSTABLE: as_col(self.solver.unstable)}
        metrics.update({k: as_col(out.metrics[k]) for k in self.task.metric_keys})
        if (out.subgoal_reward is not None) != self.task.defines_subgoal:
            raise RuntimeError(f"{type(self.task).__name__}.defines_subgoal is {self.task.defines_subgoal} but its "
                               f"evaluate() returned subgoal_reward={'None' if out.subgoal_reward is None else 'an array'}")
        subgoal = out.subgoal_reward if out.subgoal_reward is not None else np.zeros(self.num_envs)
        return TensorDict(
            {
                keys.OBSERVATION: torch.as_tensor(np.asarray(out.observation, dtype=np.float32), device=self.device),
                keys.FLUID_VELOCITY: self._field.to(self.device, copy=True),
                keys.SUBGOAL_REWARD: as_col(subgoal),
                keys.METRICS: TensorDict(metrics, batch_size=self.batch_size, device=self.device),
            },
            batch_size=self.batch_size, device=self.device,
        )

    # -- rendering ----------------------------------------------------------------------------
    def render(self, width: int = 256) -> torch.Tensor:
        """RGB frames ``[num_envs, H, W, 3]`` uint8 (works with TorchRL's PixelRenderTransform)."""
        return torch.from_numpy(self.task.decorate_frames(self.solver.render(width), self.layout.domain.size))

    @property
    def steps(self) -> np.ndarray:
        """Steps taken in the current episode of each env."""
        return self._steps.copy()
