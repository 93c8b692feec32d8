"""Replay rows that carry the following ``n - 1`` steps of a transition (multi-step SD3 layout).

The two-step target of the paper (and its n-step generalisation, Fig. 7) needs, in one replay row,
the transition ``(s, a, r, s', d)`` *and* the states, rewards and done flags that follow it:

.. code-block:: text

    row                                     one transition, as the collector wrote it
    ├── observation, action, ...            s_t, a_t (and any other root entry of step t)
    └── next                                level 1: s_{t+1}, r_t, done_t, terminated_t, truncated_t
        ├── transition_valid   (always True)
        ├── action                          a_{t+1}                       (levels < n only)
        └── next                            level 2: s_{t+2}, r_{t+1}, done_{t+1}, ...
            ├── transition_valid            True iff step t+1 exists in the same episode
            ├── action                      a_{t+2}
            └── next ...                    up to level n

Level ``k`` (key ``("next",) * k``) is the ``"next"`` block of step ``t + k - 1``. It is valid iff
steps ``t .. t+k-1`` are consecutive steps of one episode of one env:
``valid_{k+1} = valid_k & ~done_{t+k-1} & same_trajectory(t+k-1, t+k)``. Invalid levels are
zero-filled (so no data of another episode ever sits in a row) and must be ignored by the loss.
``n = 1`` gives plain transitions, ``n = 2`` the paper's ``(s, a, s', a', s'')`` rows.

:class:`NStepTransitionBuilder` turns the ``[num_envs, T]`` batches of a TorchRL collector into
such rows. It keeps the last ``n - 1`` steps of each env between batches, so the rows of the last
steps of a batch are completed with the first steps of the next batch; every step becomes the
first element of exactly one row (nothing is lost at episode ends or batch boundaries), and rows
whose continuation is already known (e.g. the episode ended inside the batch) are returned at once.

Why not :class:`torchrl.data.postprocs.MultiStep` / :class:`torchrl.envs.transforms.MultiStepTransform`?
They compute *discounted n-step returns*: they overwrite every ``("next", key)`` with the value
at ``t + n - 1``, sum the rewards into ``("next", "reward")`` and add ``steps_to_next_obs``. The
intermediate states ``s_{t+1} .. s_{t+n-1}`` and rewards are lost, so one row cannot give the
max over horizons ``max(r + γV(s'), r + γr' + γ²V(s''))`` that needs ``V`` at every intermediate
state. They also keep the done flags of step ``t``, not the shifted ones (a row ending in a
termination inside the window bootstraps from a terminal state). Hence this small builder.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from tensordict import NestedKey, TensorDictBase

NEXT = "next"
#: flag at every level of a row: True iff that level holds a real step of the row's episode
TRANSITION_VALID_KEY = "transition_valid"
#: trajectory ids written by TorchRL collectors (renewed at each reset of a sub-env)
DEFAULT_TRAJ_KEY = ("collector", "traj_ids")


def next_level_key(level: int) -> tuple[str, ...]:
    """Key of level ``level`` of a multi-step row: ``("next",) * level``."""
    if level < 1:
        raise ValueError(f"level must be >= 1, got {level}")
    return (NEXT,) * level


def _as_tuple(key: NestedKey) -> tuple[str, ...]:
    return (key,) if isinstance(key, str) else tuple(key)


def _per_step(flag: torch.Tensor, shape: torch.Size) -> torch.Tensor:
    """Reduce a flag/id of shape ``[E, L, *extra]`` to ``[E, L]``."""
    flag = flag.reshape(*shape, -1)
    return flag.any(-1) if flag.dtype == torch.bool else flag[..., 0]


def _mask_steps(td: TensorDictBase, mask: torch.Tensor) -> TensorDictBase:
    """Zero every entry of ``td`` (batch ``[E, L]``) where ``mask`` (``[E, L]``) is False."""

    def where(x: torch.Tensor) -> torch.Tensor:
        m = mask.reshape(*mask.shape, *([1] * (x.ndim - mask.ndim)))
        return torch.where(m, x, torch.zeros((), dtype=x.dtype, device=x.device))

    return td.apply(where)


def _shift_left(td: TensorDictBase, shift: int) -> TensorDictBase:
    """``out[:, t] = td[:, t + shift]``, zero-filled past the end (batch ``[E, L]``)."""
    length = td.batch_size[1]
    pad = min(shift, length)
    zeros = td[:, :pad].apply(lambda x: torch.zeros_like(x))
    return torch.cat([td[:, pad:], zeros], dim=1) if pad < length else zeros


class NStepTransitionBuilder:
    """Stateful builder of multi-step replay rows from batched collector output.

    Args:
        num_steps: ``n``, the number of transitions a row spans (``1``: plain transitions,
            ``2``: the paper's two-step rows). Rows hold levels ``1 .. n``.

    Keyword Args:
        done_key: done flag under ``"next"`` (``done = terminated | truncated``); a row never
            continues past a done step. Defaults to ``"done"``.
        traj_key: trajectory ids at the root (TorchRL collectors write ``("collector",
            "traj_ids")``); where present, a row also never continues into another trajectory
            (this catches resets without a done flag, e.g. ``reset_at_each_iter``). ``None``
            relies on the done flags only.
        following_root_keys: root entries of step ``t + k`` copied into level ``k`` of the row
            (for ``k < n``), so that the level block is itself a transition rooted at
            ``s_{t+k}``. Defaults to ``("action",)``.
        valid_key: name of the validity flag written at every level.

    Call the builder with each collector batch (``[num_envs, T]``, ``[T]`` or
    ``[workers, num_envs, T]``; time is the last batch dim) and extend the replay buffer with what
    it returns (a flat ``TensorDict`` ``[N]``, possibly empty). Call :meth:`flush` at the end of
    collection to emit the last rows with whatever continuation is known. :meth:`state_dict` /
    :meth:`load_state_dict` checkpoint the steps kept between batches.

    Examples:
        >>> builder = NStepTransitionBuilder(num_steps=2)
        >>> for batch in collector:                  # [num_envs, T]
        ...     rows = builder(batch)
        ...     if rows.numel():
        ...         replay_buffer.extend(rows)
    """

    def __init__(
        self,
        num_steps: int = 2,
        *,
        done_key: NestedKey = "done",
        traj_key: NestedKey | None = DEFAULT_TRAJ_KEY,
        following_root_keys: Sequence[NestedKey] = ("action",),
        valid_key: str = TRANSITION_VALID_KEY,
    ) -> None:
        if int(num_steps) != num_steps or num_steps < 1:
            raise ValueError(f"num_steps must be an integer >= 1, got {num_steps!r}")
        self.num_steps = int(num_steps)
        self.done_key = _as_tuple(done_key)
        self.traj_key = None if traj_key is None else _as_tuple(traj_key)
        self.following_root_keys = [_as_tuple(k) for k in following_root_keys]
        for key in self.following_root_keys:
            if key[0] == NEXT:
                raise ValueError(f"following_root_keys must be root keys, got {key!r}")
        self.valid_key = valid_key
        self._carry: TensorDictBase | None = None  # last n-1 steps of each env, [E, <=n-1]
        self._carry_emitted: torch.Tensor | None = None  # [E, <=n-1]: row already returned

    # -- public API -------------------------------------------------------------------------
    @property
    def pending(self) -> int:
        """Rows kept back because their continuation lies in the next batch."""
        if self._carry is None:
            return 0
        return int((~self._carry_emitted).sum())

    def __call__(self, batch: TensorDictBase) -> TensorDictBase:
        """Add one collector batch; return every row that is now complete (flat ``[N]``)."""
        batch = self._as_env_time(batch)
        if self._carry is not None:
            if batch.shape[0] != self._carry.shape[0]:
                raise ValueError(
                    f"batch has {batch.shape[0]} env rows but the builder holds steps of "
                    f"{self._carry.shape[0]}; use one builder per collector"
                )
            window = torch.cat([self._carry, batch], dim=1)
            emitted_before = torch.cat(
                [self._carry_emitted, torch.zeros(batch.shape, dtype=torch.bool, device=batch.device)], dim=1
            )
        else:
            window = batch
            emitted_before = torch.zeros(batch.shape, dtype=torch.bool, device=batch.device)
        rows, complete = self._assemble(window)
        emit = complete & ~emitted_before
        self._keep_tail(window, emitted_before | emit)
        return self._flatten(rows, emit)

    def flush(self) -> TensorDictBase | None:
        """Return the rows still waiting for a continuation, with what is known (the missing
        levels marked invalid), and forget them. ``None`` if nothing is pending."""
        if self.pending == 0:
            self.reset()
            return None
        rows, _ = self._assemble(self._carry)
        out = self._flatten(rows, ~self._carry_emitted)
        self._carry = self._carry_emitted = None
        return out

    def reset(self) -> None:
        """Drop the pending steps (e.g. when the collector restarts its envs)."""
        self._carry = self._carry_emitted = None

    def state_dict(self) -> dict[str, Any]:
        return {
            "num_steps": self.num_steps,
            "carry": None if self._carry is None else self._carry.clone(),
            "carry_emitted": None if self._carry_emitted is None else self._carry_emitted.clone(),
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        if state_dict["num_steps"] != self.num_steps:
            raise ValueError(
                f"state_dict was saved with num_steps={state_dict['num_steps']}, "
                f"this builder has num_steps={self.num_steps}"
            )
        carry = state_dict["carry"]
        self._carry = None if carry is None else carry.clone()
        emitted = state_dict["carry_emitted"]
        self._carry_emitted = None if emitted is None else emitted.clone()

    # -- internals --------------------------------------------------------------------------
    def _as_env_time(self, batch: TensorDictBase) -> TensorDictBase:
        if not isinstance(batch, TensorDictBase):
            raise ValueError(f"expected a TensorDict batch, got {type(batch).__name__}")
        if batch.batch_dims < 1:
            raise ValueError(f"batch must have a time dimension, got batch_size={tuple(batch.batch_size)}")
        if (NEXT, *self.done_key) not in batch.keys(True):
            raise ValueError(f"batch has no {(NEXT, *self.done_key)!r} entry (done_key={self.done_key!r})")
        if (NEXT, NEXT) in batch.keys(True):
            raise ValueError("batch already holds a ('next', 'next') block: pass raw collector batches")
        if batch.batch_dims == 1:
            batch = batch.unsqueeze(0)
        elif batch.batch_dims > 2:
            batch = batch.reshape(-1, batch.shape[-1])
        batch = batch.clone(False)
        batch.names = None  # a cat with the carry must not depend on dim names
        return batch

    def _continues(self, window: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """``cont[:, p]``: step p+1 continues the episode of step p (known and true);
        ``broken[:, p]``: the episode of step p is known not to continue past p."""
        shape = window.batch_size
        done = _per_step(window.get((NEXT, *self.done_key)), shape).bool()
        broken = done.clone()
        cont = torch.zeros_like(done)
        cont[:, :-1] = ~done[:, :-1]
        if self.traj_key is not None and self.traj_key in window.keys(True):
            traj = _per_step(window.get(self.traj_key), shape)
            changed = traj[:, 1:] != traj[:, :-1]
            cont[:, :-1] &= ~changed
            broken[:, :-1] |= changed
        return cont, broken

    def _assemble(self, window: TensorDictBase) -> tuple[TensorDictBase, torch.Tensor]:
        """Rows for every step of ``window`` ([E, L]) and whether each row is complete."""
        n = self.num_steps
        num_rows, length = window.batch_size
        cont, broken = self._continues(window)
        # valid[k - 1]: level k of the row at t holds a real step of its episode
        valid = [torch.ones_like(cont)]
        for k in range(1, n):
            cont_k = torch.zeros_like(cont)
            cont_k[:, : max(length - (k - 1), 0)] = cont[:, k - 1 :]
            valid.append(valid[-1] & cont_k)
        # complete: all n-1 following steps are there, or the episode is known to end before
        t = torch.arange(length, device=cont.device)
        full = (t + n - 1 <= length - 1).expand(num_rows, length)
        broken_later = broken.flip(1).cummax(1).values.flip(1)  # any break at t' >= t
        complete = full | broken_later

        # build the nested levels from the deepest one up
        shifted = [window] + [_shift_left(window, k) for k in range(1, n)]
        block = None
        for k in range(n, 0, -1):
            level = shifted[k - 1].get(NEXT).clone(False)
            if block is not None:
                # a_{t+k} belongs to step t+k: valid only where level k+1 is
                following = shifted[k].select(*self.following_root_keys, strict=False)
                level.update(_mask_steps(following, valid[k]))
                level.set(NEXT, block)
            # zero-fill invalid levels so no step of another episode/env leaks into the row
            level = _mask_steps(level, valid[k - 1]) if k > 1 else level
            level.set(self.valid_key, valid[k - 1].unsqueeze(-1))
            block = level
        rows = window.clone(False)
        rows.set(NEXT, block)
        return rows, complete

    def _keep_tail(self, window: TensorDictBase, emitted: torch.Tensor) -> None:
        keep = min(self.num_steps - 1, window.shape[1])
        if keep == 0:
            self._carry = self._carry_emitted = None
            return
        self._carry = window[:, -keep:].clone()
        self._carry_emitted = emitted[:, -keep:].clone()

    @staticmethod
    def _flatten(rows: TensorDictBase, mask: torch.Tensor) -> TensorDictBase:
        # time-major order: a FIFO buffer then drops the oldest steps of all envs first
        return rows.transpose(0, 1)[mask.transpose(0, 1)]
