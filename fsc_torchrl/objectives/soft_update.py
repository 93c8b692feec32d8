"""Soft target updates in one ``torch._foreach_lerp_`` call."""

from __future__ import annotations

import torch
from torchrl.objectives import SoftUpdate


class ForeachSoftUpdate(SoftUpdate):
    r"""TorchRL's :class:`~torchrl.objectives.SoftUpdate` (``θ' ← θ' + τ (θ - θ')``, same
    constructor, same pairs of target and source parameters) with one fused
    ``torch._foreach_lerp_`` over every pair.

    Why not SoftUpdate itself: its ``step`` runs ``TensorDict.data`` and ``TensorDict.lerp_`` per
    network, a tenth of a small update; the fused call over the same tensors is ~20x cheaper
    (figures: docs/design/measurements.md).
    """

    @torch.no_grad()
    def step(self) -> None:
        if not self.initialized:
            raise RuntimeError(f"{type(self).__name__} must be initialized (`init_()`) before calling step()")
        for name in self._target_names:  # completes lazily initialised target parameters
            getattr(self.loss_module, name)
        targets, sources = [], []
        for name, source in self._sources.items():
            target = self._targets.get(f"target_{name}")
            for key, value in source.items(True, True):
                target_value = target.get(key)
                if target_value.requires_grad:
                    raise RuntimeError("the target parameter is part of a graph.")
                targets.append(target_value.data)
                sources.append(value.data)
        torch._foreach_lerp_(targets, sources, 1.0 - self.eps)
