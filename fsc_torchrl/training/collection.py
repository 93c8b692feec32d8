"""How a run collects its frames: in the learner's process (``sync``) or in a simulator process
that steps the envs while the learner updates (``async``), with TorchRL's collectors.

``collector.mode`` (conf/train.yaml):

* ``sync``: TorchRL's ``Collector`` over the run's env in this process. Collection and learning
  take turns; the policy that collects batch ``b`` has every update of batches ``< b``.
* ``async``: TorchRL's ``MultiAsyncCollector`` with one worker process that owns the simulator
  (:class:`TrainingEnvFactory` builds the env there). The worker collects batch ``b + 1`` while
  the learner runs the updates of batch ``b``, so the policy lag is exactly one batch
  (``collector.frames_per_batch`` frames; a smaller batch is a smaller lag). The acting weights
  are a snapshot: the worker reads its own copy of the policy, which is refreshed from the
  trained policy only while the worker waits between batches
  (:class:`SnapshotAsyncCollector`), so batch ``b + 1`` is collected with exactly the weights
  after the updates of batches ``< b`` — independent of timing. (TorchRL's default shared-memory
  weights would let the worker see the optimiser's in-place writes in the middle of a batch.)
* ``auto`` (default): ``async`` for off-policy algorithms on a machine with at least two cores,
  else ``sync``. On-policy algorithms (PPO) always collect ``sync``: their batches must come from
  the policy being updated.

Threads: the learner runs ``torch_threads`` torch threads; the simulator process runs ``threads``
Taichi threads (``null``: the cores left to it, ``cores - torch_threads``) and one torch thread,
so the two stages do not compete for cores.

Frames stay the clock of a run: the trainer counts the frames of the batches it receives and
owes updates as a function of frames only, so a run resumed from a checkpoint reaches the same
frame and update counts. On a resume, the simulator process restarts every episode from
generators seeded by (seed, frames) (:func:`session_seed`). SIGINT reaches only the learner (the
simulator process ignores it), which checkpoints and stops; the batch in flight is dropped and
never counted.
"""

from __future__ import annotations

import copy
import logging
import signal
import time
from dataclasses import dataclass
from typing import Optional

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDict, TensorDictBase
from torchrl.collectors import Collector, MultiAsyncCollector
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform
from torchrl.envs.utils import ExplorationType

from .. import keys

log = logging.getLogger(__name__)

MODES = ("auto", "sync", "async")


def available_cores() -> int:
    from ..sim.runtime import available_cores as cores

    return cores()


def resolve_mode(collector_cfg: DictConfig, *, on_policy: bool, torch_threads: int) -> str:
    """``"sync"`` or ``"async"`` for a run on this machine, ``"ray"`` for ``collector=ray``
    (:mod:`.ray_collection`, whose settings ``validate_config`` checks); raises a ValueError
    naming a local setting that cannot hold."""
    from .ray_collection import RAY, backend

    if backend(collector_cfg) == RAY:
        return RAY
    mode = collector_cfg.get("mode", "auto")
    if mode not in MODES:
        raise ValueError(f"unknown collector.mode {mode!r}; valid: {list(MODES)}")
    cores, needed = available_cores(), int(torch_threads) + 1  # the learner's threads and one simulating
    if mode == "auto":
        return "async" if not on_policy and cores >= needed else "sync"
    if mode == "async":
        if on_policy:
            raise ValueError("collector.mode=async needs an off-policy algo: PPO learns from batches of the policy "
                             "being updated (use collector.mode=sync or auto)")
        if cores < needed:
            raise ValueError(f"collector.mode=async needs at least {needed} cores (torch_threads={torch_threads} "
                             f"learning, one simulating); this process may use {cores}: use collector.mode=sync")
    return mode


def simulator_threads(threads: Optional[int], *, mode: str, torch_threads: int) -> Optional[int]:
    """Taichi CPU threads of the simulating process: ``threads``, or in async mode the cores the
    learner leaves (``None`` in sync mode: Taichi's default, every core). Ray workers take
    ``collector.cpus_per_worker`` threads each instead (:meth:`Trainer._collector`)."""
    cores = available_cores()
    if threads is not None:
        threads = int(threads)
        if mode == "async" and threads + torch_threads > cores:
            raise ValueError(f"threads={threads} simulator threads plus torch_threads={torch_threads} learner "
                             f"threads exceed the {cores} cores of this machine in collector.mode=async")
        return threads
    if mode == "async":
        return max(1, cores - int(torch_threads))
    return None


def session_seed(seed: int, frames: int) -> int:
    """Seed of a session's simulator and exploration draws: ``seed`` for a fresh run, a
    different stream for each resume point (``frames`` already collected)."""
    if frames == 0:
        return int(seed)
    return int(np.random.SeedSequence([int(seed), int(frames)]).generate_state(1)[0])


class StepTimer(Transform):
    """Writes each env's share of the wall time of the base env's step (``sim_seconds``,
    ``[*batch, 1]``, summing to the step's time over the batch).

    Put it first in the env's transforms: its inverse runs right before the base env's step and
    its forward right after, so it times the simulator and the task's observation only."""

    def __init__(self, key: str = keys.SIM_SECONDS) -> None:
        super().__init__(in_keys=[], out_keys=[key])
        self.key = key
        self._start: Optional[float] = None

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        self._start = time.perf_counter()
        return tensordict

    def _entry(self, batch: torch.Size, seconds: float) -> torch.Tensor:
        n = max(int(np.prod(batch)), 1)
        return torch.full((*batch, 1), seconds / n, dtype=torch.float32)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        elapsed = 0.0 if self._start is None else time.perf_counter() - self._start
        next_tensordict.set(self.key, self._entry(next_tensordict.batch_size, elapsed))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        tensordict_reset.set(self.key, self._entry(tensordict_reset.batch_size, 0.0))
        return tensordict_reset

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec[self.key] = Unbounded(shape=(*observation_spec.shape, 1), dtype=torch.float32,
                                               device=observation_spec.device)
        return observation_spec


@dataclass
class TrainingEnvFactory:
    """Builds the run's training env in the simulator process (picklable: TorchRL spawns it).

    Attributes:
        cfg: the resolved run config as a plain container.
        num_envs, seed: the env's batch and seed.
        sim_threads: Taichi CPU threads there.
    """

    cfg: dict
    num_envs: int
    seed: int
    sim_threads: Optional[int]

    def __call__(self):
        from .environment import is_gym_env, make_env

        # Ctrl-C goes to the whole process group: only the learner handles it (checkpoint, stop)
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        except ValueError:  # not the main thread of its process (a Ray actor may run it elsewhere)
            pass
        torch.set_num_threads(1)
        torch.manual_seed(self.seed)  # the warm-up's random actions draw from this process's generator
        cfg = OmegaConf.create(self.cfg)
        if not is_gym_env(cfg.env):
            from ..sim import init_taichi

            init_taichi(cfg.arch, self.sim_threads, fast_compile=bool(cfg.fast_compile))
        return make_env(cfg, num_envs=self.num_envs, seed=self.seed, device=cfg.device, timed=True)


class SnapshotAsyncCollector(MultiAsyncCollector):
    """``MultiAsyncCollector`` whose workers act with a snapshot of the trained weights.

    The collector's policy is a copy (``acting_weights`` are its parameters); ``trained_weights``
    are those of the policy the learner updates. Each time the iterator refreshes the workers'
    weights (``update_at_each_batch=True``: after receiving a batch, before the worker starts
    the next), the trained weights are copied into the acting ones — the only moment the
    worker is not reading them.
    """

    def __init__(self, *args, acting_weights: TensorDictBase, trained_weights: TensorDictBase, **kwargs) -> None:
        if set(acting_weights.keys(True, True)) != set(trained_weights.keys(True, True)):
            raise ValueError("the acting copy of the policy must have the trained policy's parameters")
        self._acting_weights = acting_weights
        self._trained_weights = trained_weights
        super().__init__(*args, update_at_each_batch=True, **kwargs)

    def update_policy_weights_(self, *args, **kwargs) -> None:
        if not args and not kwargs:  # the iterator's refresh, between two batches of a worker
            with torch.no_grad():
                self._acting_weights.update_(self._trained_weights)
        super().update_policy_weights_(*args, **kwargs)


def copy_for_acting(trained_policy, wrap) -> tuple:
    """``(acting policy, core)`` for a simulator process: ``core`` is a deep copy of
    ``trained_policy`` (same parameters, its own storage) and the acting policy ``wrap(core)``
    (guide selection, exploration noise around it)."""
    core = copy.deepcopy(trained_policy)
    return wrap(core), core


def make_collector(*, mode: str, env, env_factory: Optional[TrainingEnvFactory], policy, acting_policy=None,
                   acting_core=None, trained_policy=None, frames_per_batch: int, total_frames: int,
                   random_frames: int):
    """The run's collector.

    ``sync``: TorchRL's ``Collector`` over ``env`` acting with ``policy``. ``async``: a
    :class:`SnapshotAsyncCollector` with one worker that builds its env with ``env_factory`` and
    acts with ``acting_policy``, whose ``acting_core`` (see :func:`copy_for_acting`) is refreshed
    from ``trained_policy`` every batch.
    """
    common = dict(frames_per_batch=int(frames_per_batch), total_frames=int(total_frames),
                  init_random_frames=int(random_frames) or None, exploration_type=ExplorationType.RANDOM)
    if mode == "sync":
        return Collector(env, policy, auto_register_policy_transforms=False,  # InitTracker is in the env
                         **common)
    if mode != "async":
        raise ValueError(f"unknown collection mode {mode!r}")
    return SnapshotAsyncCollector([env_factory], acting_policy, acting_weights=TensorDict.from_module(acting_core),
                                  trained_weights=TensorDict.from_module(trained_policy), **common)
