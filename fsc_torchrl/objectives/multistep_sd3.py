r"""Two-step (and n-step) SD3: the paper's lower-bounded Bellman operator (§3.2, Fig. 7).

With ``V_i = SoftQ_i`` the Boltzmann-softmax value of critic ``i``'s target (its own target
actor, see :mod:`fsc_torchrl.objectives.sd3`), a replay row ``(s, a, r, s', d, r', s'', d')``
built by :class:`~fsc_torchrl.data.NStepTransitionBuilder` and ``d = terminated``:

.. math::

    y_i = r + \gamma (1 - d)\,\max\bigl(V_i(s'),\; r' + \gamma (1 - d')\, V_i(s'')\bigr)

falling back to the one-step target ``y_i = r + γ(1 - d) V_i(s')`` when ``s''`` is not part of
the episode (the row's level 2 is not valid: ``s'`` ended the episode, or the episode was cut
off). Hence:

* termination at ``s'``: ``y = r`` (no value after a terminal state);
* truncation at ``s'``: ``y = r + γ V_i(s')`` (truncation is not termination, but ``s''``
  belongs to the next episode and is never used);
* termination at ``s''``: ``y = r + γ max(V_i(s'), r')``;
* truncation at ``s''``: ``y = r + γ max(V_i(s'), r' + γ V_i(s''))``.

**n steps** (``num_steps = n``): with levels ``k = 1..n`` of the row (state ``s_k``, reward
``r_k`` of the transition into it, termination ``d_k``), the recursion

.. math::

    M_n = V_i(s_n), \qquad
    M_k = \max\bigl(V_i(s_k),\ r_{k+1} + \gamma (1 - d_{k+1}) M_{k+1}\bigr)
          \ \text{if level } k{+}1 \text{ is valid, else } V_i(s_k), \qquad
    y_i = r_1 + \gamma (1 - d_1) M_1

equals the max over the available horizons ``h`` of the ``h``-step returns
``Σ_{j<h} γ^j r_{j+1} + γ^h (1 - d_h) V_i(s_h)``; ``n = 2`` is the formula above and ``n = 1``
plain SD3. ``operator="nstep"`` replaces the max by the continuation itself, i.e. the plain
``n``-step return from the longest available horizon (the paper's **2-SD3** baseline for
``n = 2``). Each bootstrap step uses TorchRL's TD0 estimator (``r + γ(1 - terminated)·V``).

Differences from the authors' code (reference notes C.4): ``V_i(s'')`` uses critic ``i``'s own
target actor (their code always uses actor 1 for ``s''``), the ``K`` target samples are drawn
independently at every level, and every transition is a first element of a row (none is lost at
episode ends). The authors' extra regression of the second transition (Balance) is not needed:
that transition is the first element of its own row.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey

from ..data.multistep import next_level_key, TRANSITION_VALID_KEY
from .sd3 import SD3Loss
from .twins import NUM_TWINS

#: Bellman operators over the horizons of a row
OPERATORS = ("max", "nstep")


class TwoStepSD3Loss(SD3Loss):
    r"""SD3 with the max over 1..n-step targets (paper's method; ``num_steps=2``).

    Args:
        actor_network, qvalue_network: as in :class:`SD3Loss`.

    Keyword Args:
        num_steps: ``n``, the longest horizon (rows must hold levels ``1..n``). Default 2;
            ``3`` gives the paper's :math:`\mathcal B_{3\text{-step}}`.
        operator: ``"max"`` (default, the paper's operator) or ``"nstep"`` (plain n-step return,
            the 2-SD3 baseline).
        **kwargs: every other keyword of :class:`SD3Loss` (``action_spec``, ``num_samples``,
            ``beta``, ``policy_noise``, ``noise_clip``, ...).

    A continuation into level ``k + 1`` is used only where its ``transition_valid`` flag is set
    *and* level ``k`` is not done (a guard against rows built without the builder).
    """

    @dataclass
    class _AcceptedKeys(SD3Loss._AcceptedKeys):
        """Keys of :class:`SD3Loss` plus ``transition_valid``: the validity flag written at
        every level of a multi-step row. Defaults to ``"transition_valid"``."""

        transition_valid: NestedKey = TRANSITION_VALID_KEY

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys

    def __init__(
        self,
        actor_network: TensorDictModule | list[TensorDictModule],
        qvalue_network: TensorDictModule | list[TensorDictModule],
        *,
        num_steps: int = 2,
        operator: str = "max",
        **kwargs,
    ) -> None:
        if int(num_steps) != num_steps or num_steps < 1:
            raise ValueError(f"num_steps must be an integer >= 1, got {num_steps!r}")
        if operator not in OPERATORS:
            raise ValueError(f"operator must be one of {OPERATORS}, got {operator!r}")
        self.num_steps = int(num_steps)
        self.operator = operator
        super().__init__(actor_network, qvalue_network, **kwargs)

    def _set_in_keys(self) -> None:
        super()._set_in_keys()
        keys = list(self._in_keys)
        for k in range(1, self.num_steps + 1):
            level = next_level_key(k)
            keys += [(*level, key) for key in self._state_keys]
            keys += [
                (*level, self.tensor_keys.reward),
                (*level, self.tensor_keys.done),
                (*level, self.tensor_keys.terminated),
            ]
            if k > 1:
                keys.append((*level, self.tensor_keys.transition_valid))
        self._in_keys = list(dict.fromkeys(keys))

    def _levels(self, tensordict: TensorDictBase) -> list[TensorDictBase]:
        """Level blocks ``1..n`` of the rows (each rooted at the state ``s_k``)."""
        levels = []
        for k in range(1, self.num_steps + 1):
            level = tensordict.get(next_level_key(k), None)
            if level is None:
                raise ValueError(
                    f"{type(self).__name__}(num_steps={self.num_steps}) needs rows with a "
                    f"{next_level_key(k)!r} block; build them with "
                    f"fsc_torchrl.data.NStepTransitionBuilder(num_steps={self.num_steps})"
                )
            if k > 1 and self.tensor_keys.transition_valid not in level.keys():
                raise ValueError(
                    f"rows have no {(*next_level_key(k), self.tensor_keys.transition_valid)!r} flag"
                )
            levels.append(level)
        return levels

    def _continues(self, levels: list[TensorDictBase], k: int) -> torch.Tensor:
        """``[*batch]``: level ``k + 1`` (1-based ``k``) continues the episode of level ``k``."""
        valid = levels[k].get(self.tensor_keys.transition_valid)
        done = levels[k - 1].get(self.tensor_keys.done)
        return (valid & ~done).reshape(levels[k].batch_size)

    def _target_and_next_value(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        levels = self._levels(tensordict)
        batch = tensordict.batch_size
        n = self.num_steps
        values = self._level_soft_values(levels)  # V_i at every level in one batched call: [2, n, *batch]
        continues = [self._continues(levels, k) for k in range(1, n)]  # level k -> k+1
        targets = []
        for twin in range(NUM_TWINS):
            tail = values[twin, n - 1]
            for k in range(n - 1, 0, -1):
                here = values[twin, k - 1]
                # levels[k-1] is rooted at s_k; its "next" is level k+1: r_{k+1} + γ(1-d_{k+1})·M_{k+1}
                extended = self._bootstrap(levels[k - 1], tail)
                if self.operator == "max":
                    extended = torch.maximum(here, extended)
                tail = torch.where(continues[k - 1], extended, here)
            targets.append(self._bootstrap(tensordict, tail))
        return torch.stack(targets), values[:, 0].reshape(NUM_TWINS, *batch)
