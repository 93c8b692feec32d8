r"""Pre-tanh action penalty of deterministic actors (TD3 / SD3 family), and its diagnostics.

A deterministic actor squashes its output ``u`` into the action box, ``a = tanh(u)`` (scaled).
Its loss ``-Q(s, π(s))`` pushes ``u`` wherever the critic's action gradient points; with
Adam every step has about the same size however small and noisy that gradient is, so where the
critic barely tells actions apart (fluid tasks: an action moves the solids slowly) ``u`` drifts
outwards and the actions saturate in a corner of the box, where tanh's slope leaves the actor no
gradient to come back (measured on squeeze_double_walls: docs/design/measurements.md). The penalty adds a restoring force beyond a free range ``|u| <= u_0`` (``limit``):

.. math::

    \mathcal L_{actor} = -\overline{Q(s, π(s))} + λ\ \overline{|Q|}\ \overline{\max(|u| - u_0, 0)^2}

``\overline{|Q|}`` (detached) makes ``λ`` independent of the reward scale, as the Q
normalisation of TD3+BC (Fujimoto & Gu 2021): the balance between ``-∂Q/∂u`` and the restoring
gradient is the same whether returns are 1 or 1000. With ``u_0 = atanh(0.99)`` (the training
configs) actions up to 99% of the half-range cost nothing, so bang-bang controls stay reachable,
and the penalty only keeps ``u`` out of the flat tail of tanh where no gradient is left;
``u_0 = 0`` is a plain quadratic penalty on ``u`` (it also pulls interior actions towards the
centre). ``λ = 0`` is the plain actor loss.
"""

from __future__ import annotations

import math

import torch

#: |u| above which a tanh action counts as saturated (|a| > 0.99 of its half-range)
SATURATED_PRETANH = math.atanh(0.99)
_EDGE = 1e-6


def pretanh_from_action(action: torch.Tensor, low: torch.Tensor, high: torch.Tensor) -> torch.Tensor:
    """``u = atanh(2 (a - low) / (high - low) - 1)``: the pre-squash output of a
    :class:`~fsc_torchrl.modules.ScaledTanh` actor recovered from its action (networks the
    lean path does not read; exact to float precision for unsaturated actions, clipped at the box
    edge, where it no longer carries a gradient)."""
    unit = 2.0 * (action - low) / (high - low) - 1.0
    return torch.atanh(unit.clamp(-1.0 + _EDGE, 1.0 - _EDGE))


def penalty(q: torch.Tensor, pretanh: torch.Tensor, coefficient: float, limit: float = 0.0) -> torch.Tensor:
    """Per-sample ``λ · mean|Q| · mean_d(max(|u_d| - limit, 0)²)`` (``q`` ``[*batch]``,
    ``pretanh`` ``[*batch, A]``); add it to ``-q`` before reducing."""
    excess = (pretanh.abs() - limit).clamp_min(0.0) if limit > 0 else pretanh
    return coefficient * q.detach().abs().mean() * excess.pow(2).mean(-1)


def diagnostics(pretanh: torch.Tensor) -> dict:
    """Scalars to watch a run by: mean ``|u|`` and the fraction of saturated action entries."""
    u = pretanh.detach().abs()
    return {"pretanh_abs": u.mean(), "saturated_fraction": (u > SATURATED_PRETANH).float().mean()}
