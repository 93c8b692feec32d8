"""Replay buffers of a run: TorchRL ``ReplayBuffer`` over ``LazyTensorStorage`` (RAM) or
``LazyMemmapStorage`` (disk, for runs whose rows do not fit in memory), uniform sampling.

(Prioritized replay is unavailable: torchrl's C++ extension does not load with this torch.)

Rows are the flat multi-step rows of :class:`~fsc_torchrl.data.NStepTransitionBuilder`; the
collector's bookkeeping entries that no loss reads are dropped before storage
(:func:`storable_rows`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

from omegaconf import DictConfig
from tensordict import TensorDictBase
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, RandomSampler, ReplayBuffer

from .. import keys

#: entries of a collector batch kept out of the replay buffer (logging only), at every level
NOT_STORED = (keys.METRICS, keys.EPISODE_REWARD, keys.STEP_COUNT, keys.IS_INIT, keys.SIM_SECONDS)


def make_replay_buffer(replay_cfg: DictConfig, *, device="cpu", scratch_dir: Optional[Path] = None) -> ReplayBuffer:
    """A uniform-sampling FIFO buffer of ``replay_cfg.size`` rows (``sample(batch_size)``)."""
    size = int(replay_cfg.size)
    if replay_cfg.storage == "memory":
        storage = LazyTensorStorage(size, device=device)
    elif replay_cfg.storage == "disk":
        if scratch_dir is None:
            raise ValueError("replay.storage=disk needs a scratch directory")
        Path(scratch_dir).mkdir(parents=True, exist_ok=True)
        storage = LazyMemmapStorage(size, scratch_dir=str(scratch_dir), device=device)
    else:
        raise ValueError(f"unknown replay.storage {replay_cfg.storage!r}; valid: ['memory', 'disk']")
    # no prefetch: a dumped prefetch queue can only be loaded into a buffer with the same one
    return ReplayBuffer(storage=storage, sampler=RandomSampler())


def storable_rows(batch: TensorDictBase) -> TensorDictBase:
    """``batch`` without the entries of :data:`NOT_STORED` (root and ``next``)."""
    keys = [k for k in NOT_STORED if k in batch.keys()]
    keys += [("next", k) for k in NOT_STORED if ("next", k) in batch.keys(True)]
    return batch.exclude(*keys)
