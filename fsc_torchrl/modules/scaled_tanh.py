"""The deterministic actors' output layer: a tanh squashed into the action box."""

from __future__ import annotations

import torch
from torch import nn


class ScaledTanh(nn.Module):
    """``low + (tanh(x) + 1) / 2 · (high - low)``: a deterministic action inside the spec's box
    (``tanh · max_action`` of the reference for symmetric bounds).

    Parameters
    ----------
    low, high
        The box's bounds (buffers, so that stacked twin actors stack them too).
    """

    def __init__(self, low: torch.Tensor, high: torch.Tensor):
        super().__init__()
        self.register_buffer("low", low.clone().float())
        self.register_buffer("high", high.clone().float())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.low + (torch.tanh(x) + 1.0) * 0.5 * (self.high - self.low)
