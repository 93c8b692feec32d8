"""Collection on Ray (``collector=ray``): simulator workers — local processes or nodes of a Ray
cluster — feed the one learner, through TorchRL's :class:`~torchrl.collectors.distributed.RayCollector`.

Each worker is a Ray actor holding a TorchRL ``Collector`` over its own batched env of
``collector.num_envs`` envs (built by :class:`~.collection.TrainingEnvFactory` in the actor, with
``collector.cpus_per_worker`` Taichi threads) and its own copy of the acting policy (exploration
noise and FEDG's guide selection seeded per worker). A learner batch is one batch of every worker,
``collector.frames_per_batch`` frames each (a preset runs on any number of workers whose
learner batch divides its ``total_frames``; the random warm-up is rounded up to whole batches),
concatenated along the env dimension in worker order: ``[workers * num_envs, T]``, so the
multi-step row builder and the replay see one batched env. The exploration modules hold only
constant buffers, so pushing the whole acting policy's weights changes only the trained ones
(and the observation normalisation fitted by the learner).

Schedule (:meth:`RayTrainingCollector._sync_iterator`, replacing RayCollector's own loop):

* when the parts of batch ``b`` have arrived, the trained weights are pushed to every worker
  (TorchRL's ``RayWeightSyncScheme``) and batch ``b + 1`` is requested, *then* batch ``b`` is
  handed to the learner. The workers simulate ``b + 1`` while the learner updates on ``b``: the
  policy lag is exactly one learner batch (``workers x frames_per_batch`` frames), as ``collector.mode=async``
  on one machine, and it does not depend on timing — a run with the same seeds collects the same
  data whatever the speed of its workers. (RayCollector's ``sync=True`` loop pushes and requests
  only when the learner asks for the next batch, so workers and learner take turns; its
  ``sync=False`` loop hands out batches first-ready-first-served, which mixes the workers' episode
  tails in one multi-step builder and makes a run depend on timing.)
* frames are counted when a batch reaches the learner; batches still in flight at the end or at a
  stop are dropped and never counted, so no transition is counted twice and a resumed run
  (``resume=``) reaches the trainer's frame and update counts exactly.
* a worker that dies (its process killed, its node lost) makes the collector raise
  :class:`WorkerLost` naming the worker; the trainer then writes a checkpoint at the last counted
  batch and stops with that error: ``resume=<run_dir>`` continues on new workers. (RayCollector
  itself lets Ray's ``RayActorError`` escape from its iterator.)

Ray runs on this machine when ``collector.address`` is null (a local instance, started once per
process), or joins a cluster: ``collector.address=auto`` on a cluster node, or
``ray://<head>:10001``. Ray is an optional dependency (``pip install -e ".[ray]"``).
"""

from __future__ import annotations

import logging
import os
import warnings
from typing import List, Optional, Sequence

import torch
from omegaconf import DictConfig
from tensordict import TensorDict, TensorDictBase


LOCAL, RAY = "local", "ray"
#: ``collector.backend``: where the simulator runs
BACKENDS = (LOCAL, RAY)
#: Ray's setting of its workers' nice increment (ray._private.ray_constants.RAY_WORKER_NICENESS)
RAY_WORKER_NICENESS_VAR = "RAY_worker_niceness"


class WorkerLost(RuntimeError):
    """A Ray collector worker died; the batch it was collecting is dropped (never counted)."""

    def __init__(self, worker: Optional[int], workers: int, cause: BaseException, then: str = "") -> None:
        self.worker, self.workers, self.cause = worker, workers, cause
        who = f"worker {worker} of {workers}" if worker is not None else f"one of the {workers} workers"
        super().__init__(f"Ray collector {who} died ({type(cause).__name__}: {cause}); "
                         f"the batch in flight is dropped" + (f"; {then}" if then else ""))


def backend(collector_cfg: DictConfig) -> str:
    """``collector.backend`` (``local`` for configs written before there was a choice)."""
    name = collector_cfg.get("backend", LOCAL)
    if name not in BACKENDS:
        raise ValueError(f"unknown collector.backend {name!r}; valid: {list(BACKENDS)} (collector=local|ray)")
    return name


def require_ray():
    """The ``ray`` module, or an ImportError that says how to install it."""
    try:
        import ray
    except ImportError as err:
        raise ImportError("collector=ray needs Ray: pip install -e '.[ray]' (or pip install ray)") from err
    return ray


def learner_batch_frames(collector_cfg: DictConfig) -> int:
    """Frames of one learner batch on Ray: ``collector.frames_per_batch`` from every worker."""
    return int(collector_cfg.workers) * int(collector_cfg.frames_per_batch)


def check_ray_config(collector_cfg: DictConfig, *, on_policy: bool, algo: str) -> int:
    """The number of workers of a ``collector=ray`` config; a ValueError naming a setting that
    cannot hold."""
    from .config import _positive_int as positive_int

    workers = positive_int(collector_cfg.get("workers"), "collector.workers")
    if on_policy:
        raise ValueError(f"collector=ray needs an off-policy algo: algo={algo} learns from batches of the policy "
                         f"being updated, and Ray workers act one batch behind it (use collector=local)")
    fpb = int(collector_cfg.frames_per_batch)
    batch = learner_batch_frames(collector_cfg)
    total = int(collector_cfg.total_frames)
    if total % batch:
        raise ValueError(f"collector.total_frames={total} must be a multiple of a learner batch, collector.workers={workers} "
                         f"x collector.frames_per_batch={fpb} = {batch} frames (e.g. {(total // batch + 1) * batch})")
    cpus = positive_int(collector_cfg.get("cpus_per_worker", 1), "collector.cpus_per_worker")
    if collector_cfg.get("address") is None:  # a Ray instance on this machine: its workers share its cores
        from .collection import available_cores

        if workers * cpus > available_cores():
            raise ValueError(f"collector.workers={workers} x collector.cpus_per_worker={cpus} simulator threads exceed "
                             f"the {available_cores()} cores of this machine (a local Ray instance); use fewer "
                             f"workers, or collector.address=<cluster> to run them elsewhere")
    return workers


def random_frames_of_workers(random_frames: int, learner_batch: int) -> int:
    """The warm-up's random frames on Ray: whole learner batches (each worker's share a multiple of
    its batch), so ``collector.init_random_frames`` is rounded up to one."""
    return -(-int(random_frames) // int(learner_batch)) * int(learner_batch)


def ensure_ray(collector_cfg: DictConfig) -> None:
    """Start or join Ray once per process (later collectors of the process reuse it)."""
    ray = require_ray()
    if ray.is_initialized():
        return
    address = collector_cfg.get("address")
    options = dict(address=address, include_dashboard=False, log_to_driver=bool(collector_cfg.get("worker_logs", False)),
                   logging_level=logging.WARNING)
    if address is None:
        # a local instance schedules on the cores this process may use (check_ray_config keeps
        # the workers within them)
        from .collection import available_cores

        options["num_cpus"] = available_cores()
        # Ray starts its workers 15 nice levels below the driver, so that the raylet stays
        # responsive; here they are the simulators the learner waits for, and on a busy machine
        # they starved (measured: workers at 19 beside a learner at 5). Same priority as the
        # learner, unless the user set the variable.
        os.environ.setdefault(RAY_WORKER_NICENESS_VAR, "0")
    ray.init(**options)


def worker_seeds(seed: int, workers: int) -> List[int]:
    """One seed per worker (envs, exploration noise, guide selection): ``seed`` for worker 0, so a
    one-worker run draws what ``collector=local`` would; independent streams for the others."""
    import numpy as np

    return [int(seed)] + [int(np.random.SeedSequence([int(seed), k]).generate_state(1)[0]) for k in range(1, workers)]


class _Returns:
    """A picklable ``policy_factory``: returns the acting policy it was built with (in the worker)."""

    def __init__(self, policy) -> None:
        self.policy = policy

    def __call__(self):
        return self.policy


def _ray_collector_class():
    from torchrl.collectors.distributed import RayCollector

    class RayTrainingCollector(RayCollector):
        """RayCollector with the training schedule of this module's docstring: one batch of every
        worker per learner batch, next batch requested (after a weight push) before the learner
        gets the current one, dead workers reported as :class:`WorkerLost` (found by the batch they
        no longer deliver, or by the weight push when they died after delivering it)."""

        def __init__(self, *args, trained_policy, **kwargs) -> None:
            self._trained_policy = trained_policy
            super().__init__(*args, sync=True, update_after_each_batch=False, **kwargs)

        def _push_weights(self) -> None:
            from ray.exceptions import RayActorError

            try:
                self.update_policy_weights_(TensorDict.from_module(self._trained_policy).data)
            except RayActorError as err:  # a worker that died after it delivered its batch
                raise WorkerLost(self._index_of(err), len(self.remote_collectors), err) from err

        def _index_of(self, err: BaseException) -> Optional[int]:
            """Which worker ``err`` (a RayActorError: a killed or crashed actor names itself) is
            about; None when it names none of them."""
            ids = [worker._actor_id.hex() for worker in self.remote_collectors]
            actor_id = getattr(err, "actor_id", None)
            return ids.index(actor_id) if actor_id in ids else None

        def _gather(self, pending: Sequence) -> List[TensorDictBase]:
            import ray
            from ray.exceptions import RayActorError

            parts = []
            for index, ref in enumerate(pending):
                try:
                    parts.append(ray.get(ref))
                except RayActorError as err:
                    raise WorkerLost(index, len(pending), err) from err
            return parts

        def _request(self) -> list:
            return [worker.next.remote() for worker in self.remote_collectors]

        def _sync_iterator(self):
            pending = self._request()  # with the weights pushed by make_ray_collector
            while self.collected_frames < self.total_frames:
                parts = self._gather(pending)
                pending = []
                batch = torch.cat(parts, dim=0)
                if self.collected_frames + batch.numel() < self.total_frames:
                    self._push_weights()
                    pending = self._request()
                self.collected_frames += batch.numel()
                yield batch

        def shutdown(self, timeout: Optional[float] = None, shutdown_ray: bool = False, **_) -> None:
            """Stop the workers (``close_env`` and the like of local collectors are accepted and
            ignored: the workers close their envs when they stop)."""
            import ray

            for worker in list(self.remote_collectors):
                try:
                    ray.kill(worker, no_restart=True)
                except Exception:  # already dead
                    pass
            self._remote_collectors = []
            self._weight_sync_schemes = None  # their process groups went with the workers
            self._runtime_lease.release()
            if shutdown_ray:
                ray.shutdown()

    return RayTrainingCollector


def make_ray_collector(*, collector_cfg: DictConfig, env_factories: Sequence, acting_policies: Sequence,
                       trained_policy, frames_per_batch: int, total_frames: int, random_frames: int):
    """A :class:`RayTrainingCollector` with one worker per ``env_factories[i]`` / ``acting_policies[i]``
    (same structure as ``trained_policy``, whose weights are pushed every batch)."""
    from torchrl.envs.utils import ExplorationType

    ensure_ray(collector_cfg)
    workers = len(env_factories)
    remote = {"num_cpus": int(collector_cfg.get("cpus_per_worker", 1)),
              "memory": int(float(collector_cfg.get("worker_memory_gb", 2.0)) * 1024 ** 3)}
    cls = _ray_collector_class()
    with warnings.catch_warnings():
        # "the policy is not an nn.Module ... update_policy_weights_ will be a no-op": the workers
        # build their policies from policy_factory, and the weights are pushed below and every batch
        warnings.filterwarnings("ignore", message="The policy is not an nn.Module")
        collector = cls(list(env_factories), policy_factory=[_Returns(p) for p in acting_policies],
                        trained_policy=trained_policy, frames_per_batch=int(frames_per_batch),
                        total_frames=int(total_frames), init_random_frames=int(random_frames),
                        exploration_type=ExplorationType.RANDOM,
                        collector_kwargs={"auto_register_policy_transforms": False},  # InitTracker is in the env
                        remote_configs=remote, num_collectors=workers)
    try:
        collector._push_weights()  # the first batch acts with the trained policy's weights too
    except Exception:
        collector.shutdown()
        raise
    return collector
