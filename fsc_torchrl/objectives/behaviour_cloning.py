r"""Behaviour cloning on demonstration rows, for the deterministic actors (TD3 / SD3 family).

With demonstrations in the replay (rows whose ``demonstration`` flag is True, e.g. the scripted
controller's warm-up of ``collector.init_policy=heuristic``), each actor's loss gains, per row,

.. math::

    \lambda \cdot \overline{|Q|} \cdot d \cdot f \cdot \tfrac{1}{A}\lVert \pi(s) - a \rVert^2,
    \qquad f = [\,Q(s, a) > Q(s, \pi(s))\,]

with ``d`` the row's flag, ``a`` its stored action and ``A`` the action dimension. The scale
:math:`\overline{|Q|}` (the batch mean of the actor's own critic, no gradient) makes ``λ``
independent of the reward scale: dividing the whole loss by it gives TD3+BC's
:math:`-Q/\overline{|Q|} + \lambda\,(\pi(s) - a)^2` (Fujimoto & Gu 2021; their α = 2.5 is
λ = 0.4). ``f`` is the Q-filter of Nair et al. 2018 ("Overcoming exploration in RL with
demonstrations"): the actor imitates a demonstration only where its critic rates the
demonstrated action above its own, so the term fades where the actor has learned better, and a
poor demonstration is not copied. ``q_filter=False`` clones every demonstration row.

Why this is written here: TorchRL's TD3Loss has no such term, and the rows' flag is ours
(:class:`~fsc_torchrl.training.trainer.Trainer` sets it on the warm-up's rows).
"""

from __future__ import annotations

from typing import Optional

import torch

#: replay key of the per-row flag: True on rows a demonstrator (not the actor) acted in
DEMONSTRATION_KEY = "demonstration"


def check_weight(weight: float) -> float:
    if isinstance(weight, bool) or not isinstance(weight, (int, float)) or not weight >= 0:
        raise ValueError(f"bc_weight must be a number >= 0 (0: off), got {weight!r}")
    return float(weight)


def demonstration_flags(tensordict, key) -> torch.Tensor:
    """The rows' demonstration flags; a KeyError naming ``key`` when the rows have none."""
    flags = tensordict.get(key, None)
    if flags is None:
        raise KeyError(f"bc_weight > 0 reads each row's demonstration flag {key!r}, and these rows have none: "
                       f"flag the rows (True where a demonstrator acted), e.g. with collector.init_policy=heuristic")
    return flags


def bc_term(q: torch.Tensor, action: torch.Tensor, demo_action: torch.Tensor, demonstration: torch.Tensor,
            weight: float, q_demo: Optional[torch.Tensor] = None) -> tuple[torch.Tensor, dict]:
    """``(per-row term [*batch], diagnostics)`` for one actor: ``q`` its critic at ``π(s)``
    ``[*batch]``, ``action`` = ``π(s)`` and ``demo_action`` ``[*batch, A]``, ``demonstration`` the
    rows' flags ``[*batch]``; ``q_demo`` = ``Q(s, a)`` turns the Q-filter on (None: off).
    Diagnostics: ``bc_fraction``, the fraction of rows cloned, and ``bc_error``, the mean squared
    action error on the demonstration rows (0 when the batch has none)."""
    q_scale = q.detach()
    flags = demonstration.reshape(q.shape).to(q.dtype)
    cloned = flags if q_demo is None else flags * (q_demo.detach() > q_scale).to(q.dtype)
    error = (action - demo_action.to(action.dtype)).pow(2).mean(-1)
    term = weight * q_scale.abs().mean() * cloned * error
    demos = flags.sum()
    diagnostics = {"bc_fraction": cloned.mean().detach(),
                   "bc_error": ((error.detach() * flags).sum() / demos.clamp_min(1.0))}
    return term, diagnostics
