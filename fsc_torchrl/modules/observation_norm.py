"""Observation normalisation inside the networks: ``(o - mean) / std`` over the first ``width``
features of a network's input, with statistics fitted once from the warm-up frames.

Why in the networks and not as an env transform (TorchRL's ``ObservationNorm`` / ``VecNorm``):
the statistics then travel with the weights everywhere a network is used — the loss's stacked
twins and target copies, the acting copy in the simulator process (the weight snapshot carries
buffers), checkpoints, exported controllers, the evaluation env — while the replay keeps raw
observations, so rows stored before and after the fit read the same. They are fitted once, from
the uniform-random warm-up frames (as ``ObservationNorm.init_stats`` does from random rollouts),
and then frozen: a critic trained on moving statistics would chase its own inputs.
"""

from __future__ import annotations

from typing import Iterable

import torch
from tensordict import TensorDictBase
from torch import nn

#: buffer names; :func:`fit_observation_norm` finds every copy of the statistics by them
LOC, SCALE, COUNT = "obs_loc", "obs_scale", "obs_count"
#: features whose standard deviation over the fitting rows is below this keep scale 1: constant
#: slots (e.g. an unused ball slot) are centred but not blown up
MIN_STD = 1e-3


class ObservationNormalizer(nn.Module):
    """``clamp((x[..., :width] - obs_loc) / obs_scale, -clip, clip)``, the other features of
    ``x`` (e.g. the critic's action) passed through.

    Parameters
    ----------
    width
        Normalised features: the observation's, at the front of the input.
    clip
        Bound of a normalised feature (a state far outside the warm-up's range stays finite in scale).

    Until :func:`fit_observation_norm` writes its statistics (``obs_count == 0``: mean 0, std 1)
    it only clips.
    """

    def __init__(self, width: int, clip: float = 10.0) -> None:
        super().__init__()
        if int(width) != width or width < 1:
            raise ValueError(f"ObservationNormalizer width must be a positive integer, got {width!r}")
        if not clip > 0:
            raise ValueError(f"ObservationNormalizer needs clip > 0, got {clip!r}")
        self.width, self.clip = int(width), float(clip)
        self.register_buffer(LOC, torch.zeros(self.width))
        self.register_buffer(SCALE, torch.ones(self.width))
        self.register_buffer(COUNT, torch.zeros(()))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return normalize(x, getattr(self, LOC), getattr(self, SCALE), self.clip)

    def extra_repr(self) -> str:
        return f"width={self.width}, clip={self.clip}"


def normalize(x: torch.Tensor, loc: torch.Tensor, scale: torch.Tensor, clip: float) -> torch.Tensor:
    """The normaliser's function; ``loc``/``scale`` broadcast against ``x[..., :width]`` (stacked
    copies: ``[T, 1, width]`` against ``[N, D]`` or ``[T, N, D]`` gives ``[T, N, D]``)."""
    width = loc.shape[-1]
    if x.shape[-1] < width:
        raise ValueError(f"ObservationNormalizer of width {width} got an input of {x.shape[-1]} features")
    head = ((x[..., :width] - loc) / scale).clamp(-clip, clip)
    if x.shape[-1] == width:
        return head
    rest = x[..., width:]
    return torch.cat([head, rest.expand(*head.shape[:-1], rest.shape[-1])], -1)


def observation_statistics(observations: torch.Tensor, min_std: float = MIN_STD) -> tuple[torch.Tensor, torch.Tensor]:
    """``(mean, std)`` over the rows of ``observations`` ``[N, width]``; std below ``min_std``: 1."""
    observations = observations.reshape(-1, observations.shape[-1]).double()
    if observations.shape[0] < 2:
        raise ValueError(f"observation statistics need at least 2 rows, got {observations.shape[0]}")
    if not torch.isfinite(observations).all():
        raise ValueError("observation statistics: the observations hold non-finite values")
    mean, std = observations.mean(0), observations.std(0)
    std = torch.where(std < min_std, torch.ones_like(std), std)
    return mean.float(), std.float()


def _normalizers(module: nn.Module) -> list[ObservationNormalizer]:
    return [m for m in module.modules() if isinstance(m, ObservationNormalizer)]


def fit_observation_norm(module: nn.Module, observations: torch.Tensor, min_std: float = MIN_STD) -> int:
    """Write the statistics of ``observations`` ``[N, width]`` into every copy of the
    normalisers in ``module`` (a network, a TorchRL loss or policy): the ``ObservationNormalizer``
    submodules and, in a loss's functional parameters (``TensorDictParams``, stacked twins and
    target copies), every ``obs_loc`` / ``obs_scale`` / ``obs_count`` leaf. Returns the number of
    tensors written (0: ``module`` has no normaliser)."""
    normalizers = _normalizers(module)
    mean, std = observation_statistics(observations, min_std)
    values = {LOC: mean, SCALE: std, COUNT: torch.tensor(float(observations.reshape(-1, mean.shape[-1]).shape[0]))}
    written = 0
    with torch.no_grad():
        for norm in normalizers:
            if norm.width != mean.shape[-1]:
                raise ValueError(f"observation statistics of {mean.shape[-1]} features for a normaliser of width {norm.width}")
            for name, value in values.items():
                getattr(norm, name).copy_(value)
                written += 1
        for params in _param_dicts(module):
            for key in list(params.keys(True, True)):
                name = _leaf_name(key)
                if name in values:
                    leaf = params.get(key)
                    if name != COUNT and leaf.shape[-1] != mean.shape[-1]:
                        raise ValueError(f"observation statistics of {mean.shape[-1]} features for a normaliser "
                                         f"of width {leaf.shape[-1]} ({key})")
                    leaf.copy_(values[name].to(leaf).expand_as(leaf))
                    written += 1
    return written


def _leaf_name(key) -> str:
    return key[-1] if isinstance(key, tuple) else key


def _param_dicts(module: nn.Module) -> Iterable[TensorDictBase]:
    return [m for m in module.modules() if isinstance(m, TensorDictBase)]


def _counts(module: nn.Module) -> list[torch.Tensor]:
    """The ``obs_count`` of every copy: a loss's functional copies if it has any (TorchRL losses
    keep their networks out of ``modules()``), else the normaliser submodules."""
    counts = [params.get(key) for params in _param_dicts(module) for key in params.keys(True, True)
              if _leaf_name(key) == COUNT]
    return counts or [getattr(n, COUNT) for n in _normalizers(module)]


def is_fitted(module: nn.Module) -> bool:
    """Whether ``module`` has a normaliser and every copy of its statistics was fitted."""
    counts = _counts(module)
    return bool(counts) and all(bool((c > 0).all()) for c in counts)


def has_observation_norm(module: nn.Module) -> bool:
    return bool(_counts(module))
