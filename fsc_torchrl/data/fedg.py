r"""FEDG data side (paper §4, Algorithm 1) and the reward baselines of Fig. 13.

Algorithm 1 stores every transition in buffer D with the task reward ``r``, and — only where the
sub-goal is *not* reached at the state the action was taken in, ``r_Ω(s) = 0`` — also in buffer
D_Ω with the sub-goal reward. The sub-goal reward of the transition ``s → s'`` is the env's
``r_Ω(s')`` (``("next", "subgoal_reward")``), as in the authors' code (``0.05·I_Ω(s_{t+1})``).

* :class:`FEDGRouter` splits replay rows (plain or multi-step, see
  :class:`~fsc_torchrl.data.NStepTransitionBuilder`) into the two buffers: D rows get
  ``guide_bit = 0`` at every level, D_Ω rows ``guide_bit = 1`` and the sub-goal reward at every
  level (so the actor and critic of the shared FEDG networks see which task a row belongs to).
* :class:`MixedReplaySampler` draws one training batch from both buffers (1:1 by default, as the
  authors' 256 + 256); a loss update on it trains the shared networks for both tasks.
* :class:`CurriculumReward` (the low-level reward for the first 25% of the training frames, the
  task reward afterwards) and :class:`RewardMerge` (``r + w·r_Ω``) are the two baselines of
  Fig. 13; apply them to sampled batches of a single buffer.

All relabelling works on shallow copies: stored rows are never modified.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from tensordict import NestedKey, TensorDictBase

from .. import keys
from ..keys import subgoal_reached

NEXT = "next"
#: the paper's curriculum switch: low-level reward for the first 25% of the steps
DEFAULT_CURRICULUM_FRACTION = 0.25


def _as_tuple(key: NestedKey) -> tuple[str, ...]:
    return (key,) if isinstance(key, str) else tuple(key)


def next_levels(rows: TensorDictBase) -> list[tuple[str, ...]]:
    """Keys ``("next",), ("next", "next"), ...`` of every transition level present in ``rows``."""
    levels, key = [], (NEXT,)
    while key in rows.keys(True):
        levels.append(key)
        key = (*key, NEXT)
    if not levels:
        raise ValueError("rows have no 'next' block: expected transitions (s, a, next=(s', r, done))")
    return levels


def relabel_rewards(
    rows: TensorDictBase,
    reward_fn: Callable[[TensorDictBase], torch.Tensor],
    *,
    reward_key: NestedKey = "reward",
) -> TensorDictBase:
    """Shallow copy of ``rows`` where the reward of every level is ``reward_fn(level_block)``."""
    out = rows.clone(False)
    for level in next_levels(out):
        block = out.get(level)
        block.set(_as_tuple(reward_key), reward_fn(block))
    return out


def _require(rows: TensorDictBase, keys: Sequence[tuple[str, ...]]) -> None:
    missing = [k for k in keys if k not in rows.keys(True)]
    if missing:
        raise ValueError(f"rows lack the entries {missing}")


class FEDGRouter:
    """Route replay rows to D (task) and D_Ω (guide) as in Algorithm 1.

    Keyword Args:
        reward_key: the task reward under each ``next`` level. Default ``"reward"``.
        subgoal_reward_key: ``r_Ω`` of a state (root: ``r_Ω(s)``, level ``k``: ``r_Ω(s_k)``).
        guide_bit_key: the guide bit written at the root and every level (``[N, 1]`` float).
        subgoal_atol: the sub-goal counts as reached where ``|r_Ω| > subgoal_atol``.
        subgoal_terminates: end the guide's episode where Ω is reached (``terminated`` and
            ``done`` set at levels whose state is in Ω), so the guide is trained to *reach* Ω
            and never bootstraps from states inside it, whose values D_Ω does not train. Off
            by default (the paper's Algorithm 1).
        terminated_key, done_key: the flags set by ``subgoal_terminates``.
    """

    def __init__(
        self,
        *,
        reward_key: NestedKey = "reward",
        subgoal_reward_key: NestedKey = keys.SUBGOAL_REWARD,
        guide_bit_key: NestedKey = keys.GUIDE_BIT,
        subgoal_atol: float = 0.0,
        subgoal_terminates: bool = False,
        terminated_key: NestedKey = "terminated",
        done_key: NestedKey = "done",
    ) -> None:
        if not subgoal_atol >= 0:
            raise ValueError(f"subgoal_atol must be >= 0, got {subgoal_atol!r}")
        self.reward_key = _as_tuple(reward_key)
        self.subgoal_reward_key = _as_tuple(subgoal_reward_key)
        self.guide_bit_key = _as_tuple(guide_bit_key)
        self.subgoal_atol = float(subgoal_atol)
        self.subgoal_terminates = bool(subgoal_terminates)
        self.terminated_key = _as_tuple(terminated_key)
        self.done_key = _as_tuple(done_key)

    def guide_mask(self, rows: TensorDictBase) -> torch.Tensor:
        """``[N]``: rows whose first state is outside Ω (``r_Ω(s) = 0``), the D_Ω rows."""
        _require(rows, [self.subgoal_reward_key])
        subgoal = rows.get(self.subgoal_reward_key).reshape(*rows.batch_size, -1)
        return ~subgoal_reached(subgoal, self.subgoal_atol).any(-1)

    def _with_bit(self, rows: TensorDictBase, bit: float) -> TensorDictBase:
        out = rows.clone(False)
        value = torch.full((*rows.batch_size, 1), bit, dtype=torch.get_default_dtype(), device=rows.device)
        out.set(self.guide_bit_key, value)
        for level in next_levels(out):
            out.get(level).set(self.guide_bit_key, value.clone())
        return out

    def task_rows(self, rows: TensorDictBase) -> TensorDictBase:
        """Every row, for D: task reward, guide bit 0."""
        return self._with_bit(rows, 0.0)

    def guide_rows(self, rows: TensorDictBase) -> TensorDictBase:
        """The rows with ``r_Ω(s) = 0``, for D_Ω: sub-goal reward at every level, guide bit 1."""
        levels = next_levels(rows)
        _require(rows, [(*level, *self.subgoal_reward_key) for level in levels])
        selected = rows[self.guide_mask(rows)]
        out = relabel_rewards(
            self._with_bit(selected, 1.0),
            lambda block: block.get(self.subgoal_reward_key).reshape(block.get(self.reward_key).shape).to(
                block.get(self.reward_key).dtype
            ),
            reward_key=self.reward_key,
        )
        if self.subgoal_terminates:
            for level in levels:
                block = out.get(level)
                reached = subgoal_reached(block.get(self.subgoal_reward_key), self.subgoal_atol)
                for key in (self.terminated_key, self.done_key):
                    flag = block.get(key)
                    block.set(key, flag | reached.reshape(flag.shape))
        return out

    def split(self, rows: TensorDictBase) -> tuple[TensorDictBase, TensorDictBase]:
        """``(rows for D, rows for D_Ω)``."""
        return self.task_rows(rows), self.guide_rows(rows)

    def extend(self, rows: TensorDictBase, task_buffer, guide_buffer) -> tuple[int, int]:
        """Add ``rows`` to both buffers; return how many rows each received."""
        task, guide = self.split(rows)
        if task.numel():
            task_buffer.extend(task)
        if guide.numel():
            guide_buffer.extend(guide)
        return task.numel(), guide.numel()


class MixedReplaySampler:
    """Training batches drawn from D and D_Ω in a fixed ratio (default 1:1).

    Args:
        task_buffer, guide_buffer: TorchRL replay buffers holding rows of the same layout (as
            written by :class:`FEDGRouter`).

    Keyword Args:
        ratio: ``(task, guide)`` weights of the batch split. Default ``(1, 1)``.
        batch_per_buffer: draw ``batch_size`` rows from *each* buffer (a batch of twice the
            size; ``ratio`` unused), as the authors' code (256 from D and 256 from D_Ω per
            update). Default False: one ``batch_size`` batch split by ``ratio``.

    While D_Ω is still empty the whole batch comes from D (and vice versa).

    Not TorchRL's ``ReplayBufferEnsemble``: it either splits a batch equally between its buffers
    (``sample_from_all``) or picks buffers at random (``p``), so it has no fixed, configurable
    D : D_Ω ratio, and it tags rows with buffer ids instead of returning one flat batch.
    """

    def __init__(self, task_buffer, guide_buffer, *, ratio: Sequence[float] = (1.0, 1.0),
                 batch_per_buffer: bool = False) -> None:
        if len(ratio) != 2 or min(ratio) < 0 or sum(ratio) <= 0:
            raise ValueError(f"ratio must be two non-negative weights, not both 0, got {tuple(ratio)!r}")
        if not isinstance(batch_per_buffer, bool):
            raise ValueError(f"batch_per_buffer must be true or false, got {batch_per_buffer!r}")
        self.task_buffer = task_buffer
        self.guide_buffer = guide_buffer
        self.ratio = (float(ratio[0]), float(ratio[1]))
        self.batch_per_buffer = batch_per_buffer

    def split_batch(self, batch_size: int) -> tuple[int, int]:
        """``(from D, from D_Ω)`` for a batch of ``batch_size`` rows."""
        if int(batch_size) != batch_size or batch_size < 1:
            raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
        has_task, has_guide = len(self.task_buffer) > 0, len(self.guide_buffer) > 0
        if not (has_task or has_guide):
            raise ValueError("both replay buffers are empty")
        if self.batch_per_buffer:
            return (batch_size if has_task else 0), (batch_size if has_guide else 0)
        task_weight = self.ratio[0] if has_task else 0.0
        guide_weight = self.ratio[1] if has_guide else 0.0
        if task_weight + guide_weight == 0:
            raise ValueError(f"the only non-empty buffer has ratio weight 0 (ratio={self.ratio})")
        num_guide = int(round(batch_size * guide_weight / (task_weight + guide_weight)))
        return batch_size - num_guide, num_guide

    def sample(self, batch_size: int) -> TensorDictBase:
        num_task, num_guide = self.split_batch(batch_size)
        parts = []
        if num_task:
            parts.append(self.task_buffer.sample(num_task))
        if num_guide:
            parts.append(self.guide_buffer.sample(num_guide))
        return parts[0] if len(parts) == 1 else torch.cat(parts, 0)


class CurriculumReward:
    """Curriculum baseline (Fig. 13): train on ``r_Ω`` for the first ``switch_fraction`` of the
    frames, then on the task reward ``r``.

    Args:
        total_frames: the training budget in env frames.
        switch_fraction: fraction of ``total_frames`` trained on the low-level reward. Default 0.25.

    Keyword Args:
        reward_key, subgoal_reward_key: as in :class:`FEDGRouter`.

    ``schedule(batch, frames)`` returns a relabelled shallow copy of a sampled ``batch``.
    """

    def __init__(
        self,
        total_frames: int,
        switch_fraction: float = DEFAULT_CURRICULUM_FRACTION,
        *,
        reward_key: NestedKey = "reward",
        subgoal_reward_key: NestedKey = keys.SUBGOAL_REWARD,
    ) -> None:
        if total_frames <= 0:
            raise ValueError(f"total_frames must be > 0, got {total_frames!r}")
        if not 0.0 <= switch_fraction <= 1.0:
            raise ValueError(f"switch_fraction must be in [0, 1], got {switch_fraction!r}")
        self.total_frames = total_frames
        self.switch_fraction = float(switch_fraction)
        self.reward_key = _as_tuple(reward_key)
        self.subgoal_reward_key = _as_tuple(subgoal_reward_key)

    def uses_subgoal_reward(self, frames: int) -> bool:
        """Whether the low-level reward is in use after ``frames`` collected frames."""
        return frames < self.switch_fraction * self.total_frames

    def __call__(self, batch: TensorDictBase, frames: int) -> TensorDictBase:
        if not self.uses_subgoal_reward(frames):
            return batch
        return relabel_rewards(
            batch,
            lambda block: block.get(self.subgoal_reward_key).reshape(block.get(self.reward_key).shape),
            reward_key=self.reward_key,
        )


class RewardMerge:
    """Reward-merge baseline (Fig. 13): train on ``r + subgoal_weight · r_Ω``.

    Keyword Args:
        subgoal_weight: weight of the sub-goal reward. Default 1 (the plain sum).
        reward_key, subgoal_reward_key: as in :class:`FEDGRouter`.

    ``merge(batch, frames=None)`` returns a relabelled shallow copy (``frames`` is ignored; it
    keeps the interface of :class:`CurriculumReward`).
    """

    def __init__(
        self,
        subgoal_weight: float = 1.0,
        *,
        reward_key: NestedKey = "reward",
        subgoal_reward_key: NestedKey = keys.SUBGOAL_REWARD,
    ) -> None:
        self.subgoal_weight = float(subgoal_weight)
        self.reward_key = _as_tuple(reward_key)
        self.subgoal_reward_key = _as_tuple(subgoal_reward_key)

    def __call__(self, batch: TensorDictBase, frames: int | None = None) -> TensorDictBase:
        def merged(block: TensorDictBase) -> torch.Tensor:
            reward = block.get(self.reward_key)
            return reward + self.subgoal_weight * block.get(self.subgoal_reward_key).reshape(reward.shape)

        return relabel_rewards(batch, merged, reward_key=self.reward_key)
