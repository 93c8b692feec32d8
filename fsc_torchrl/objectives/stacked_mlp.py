r"""A lean forward pass of MLP networks over (stacked) functional parameters, for the losses.

TorchRL's losses evaluate twin networks with ``vmap`` over a ``TensorDictModule`` whose
parameters are swapped in from a stacked ``TensorDictParams`` (``[2, ...]`` leaves): many
Python-level TensorDict / vmap calls per update for a handful of matrix products (figures:
docs/design/measurements.md). :class:`StackedMLP`
reads the same parameters and computes the same function with a handful of tensor operations:

* ``nn.Linear``: one ``torch.baddbmm`` for all twins with the bias fused (``F.linear`` for
  unstacked parameters);
* :class:`~fsc_torchrl.modules.ObservationNormalizer` (its statistics buffers stacked like the
  parameters), ``nn.LayerNorm`` (over the last dim), parameter-free elementwise modules (ReLU, Tanh, ELU, ...)
  and :class:`~fsc_torchrl.modules.ScaledTanh` (its ``low``/``high`` buffers stacked
  like the parameters);
* a first ``Linear`` over concatenated inputs (``torchrl.modules.MLP`` reading
  ``[observation, action]``) can be split by input (:meth:`StackedMLP.sampled`): the state part
  is computed once per state and only the action part once per sampled action, the same math
  with ~37% fewer FLOPs in the SD3 target at the paper scale (K = 50);
* a final ``NormalParamExtractor`` (SAC's Gaussian head), applied as it is: the module then
  returns ``(loc, scale)`` for its two ``out_keys``.

:meth:`StackedMLP.from_module` returns ``None`` for any module it does not understand (e.g. FEDG's
``TensorDictSequential(AppendGuideBit, ...)``, dropout, custom layers); the losses then keep
TorchRL's vmap path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.modules import MLP

from ..modules.observation_norm import COUNT, LOC, SCALE, ObservationNormalizer, normalize
from ..modules.scaled_tanh import ScaledTanh

#: parameter- and buffer-free modules applied as they are (elementwise, shape preserving)
ELEMENTWISE = (nn.ReLU, nn.Tanh, nn.ELU, nn.LeakyReLU, nn.SiLU, nn.GELU, nn.Sigmoid, nn.Softplus, nn.Mish,
               nn.SELU, nn.CELU, nn.Hardtanh, nn.Identity)
_INPLACE = {nn.ReLU: torch.relu_, nn.Tanh: torch.tanh_, nn.Sigmoid: torch.sigmoid_}
_SEQUENTIAL_FORWARDS = (nn.Sequential.forward, MLP.forward)

Key = tuple


def flat_inputs(blocks: TensorDictBase | Sequence[TensorDictBase], keys: Sequence) -> list[torch.Tensor]:
    """One ``[N, D]`` tensor per key: the entries of ``blocks`` with their batch dims flattened
    (several blocks: concatenated in order)."""
    if isinstance(blocks, TensorDictBase):
        blocks = [blocks]
    out = []
    for key in keys:
        values = [block.get(key) for block in blocks]
        values = [v.reshape(-1, v.shape[-1]) for v in values]
        out.append(values[0] if len(values) == 1 else torch.cat(values))
    return out


def linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None, stacked: bool) -> torch.Tensor:
    """``x @ weight^T + bias``; stacked: ``weight`` ``[T, out, in]``, ``x`` ``[N, in]`` (shared by
    the copies) or ``[T, N, in]``, one ``baddbmm`` with the bias fused -> ``[T, N, out]``."""
    if not stacked:
        return F.linear(x, weight, bias)
    if x.ndim == 2:
        x = x.expand(weight.shape[0], *x.shape)
    if bias is None:
        return torch.bmm(x, weight.transpose(1, 2))
    return torch.baddbmm(bias.unsqueeze(1), x, weight.transpose(1, 2))


@dataclass(frozen=True)
class _Linear:
    weight: int  # index into the parameter leaves
    bias: int | None

    def __call__(self, x: torch.Tensor, leaves: Sequence[torch.Tensor], stacked: bool, overwrite: bool) -> torch.Tensor:
        return linear(x, leaves[self.weight], None if self.bias is None else leaves[self.bias], stacked)


@dataclass(frozen=True)
class _LayerNorm:
    weight: int | None
    bias: int | None
    width: int
    eps: float

    def __call__(self, x: torch.Tensor, leaves: Sequence[torch.Tensor], stacked: bool, overwrite: bool) -> torch.Tensor:
        weight = None if self.weight is None else leaves[self.weight]
        bias = None if self.bias is None else leaves[self.bias]
        if not stacked:
            return F.layer_norm(x, (self.width,), weight, bias, self.eps)
        x = F.layer_norm(x, (self.width,), None, None, self.eps)
        if weight is not None:
            x = x * weight.unsqueeze(1) if bias is None else torch.addcmul(bias.unsqueeze(1), x, weight.unsqueeze(1))
        elif bias is not None:
            x = x + bias.unsqueeze(1)
        return x


@dataclass(frozen=True)
class _Elementwise:
    module: nn.Module
    inplace: Callable | None  # the in-place version, used on temporaries where no gradient is recorded

    def __call__(self, x: torch.Tensor, leaves: Sequence[torch.Tensor], stacked: bool, overwrite: bool) -> torch.Tensor:
        if overwrite and self.inplace is not None and not torch.is_grad_enabled():
            return self.inplace(x)
        return self.module(x)


@dataclass(frozen=True)
class _ScaledTanh:
    low: int
    high: int

    def __call__(self, x: torch.Tensor, leaves: Sequence[torch.Tensor], stacked: bool, overwrite: bool) -> torch.Tensor:
        low, high = leaves[self.low], leaves[self.high]
        if stacked:
            low, high = low.unsqueeze(1), high.unsqueeze(1)
        return low + (torch.tanh(x) + 1.0) * 0.5 * (high - low)


@dataclass(frozen=True)
class _ObservationNorm:
    loc: int
    scale: int
    clip: float

    def __call__(self, x: torch.Tensor, leaves: Sequence[torch.Tensor], stacked: bool, overwrite: bool) -> torch.Tensor:
        loc, scale = leaves[self.loc], leaves[self.scale]
        if stacked:  # [T, 1, width]: a shared input [N, D] becomes [T, N, D]
            loc, scale = loc.unsqueeze(1), scale.unsqueeze(1)
        return normalize(x, loc, scale, self.clip)


def cached_leaves(loss: torch.nn.Module, plan: "StackedMLP", params_name: str, detach: bool = False,
                  index: int | slice | None = None) -> list[torch.Tensor]:
    """:meth:`StackedMLP.leaves` of ``getattr(loss, params_name)``, cached in the loss.

    ``index`` selects stacked copies (``0``: the first, unstacked; ``slice(1, None)``: the others).
    The cache lives beside TorchRL's own caches (``loss._cache*``, e.g. the detached critic
    parameters), so it is cleared with them when the loss is moved (``LossModule._erase_cache``);
    parameter updates are in place and need no refresh.
    """
    cache = loss.__dict__.setdefault("_cache_stacked_mlp_leaves", {})
    key = (id(plan), params_name, detach, str(index))
    leaves = cache.get(key)
    if leaves is None:
        leaves = plan.leaves(getattr(loss, params_name), detach)
        if index is not None:
            leaves = [leaf[index] for leaf in leaves]
        cache[key] = leaves
    return leaves


class StackedMLP:
    """The forward pass of a ``TensorDictModule`` MLP as plain tensor operations.

    Build it with :meth:`from_module`; call it with the module's parameters as a
    ``TensorDictBase`` (batch ``[T]``: ``T`` stacked copies, e.g. twin critics; batch ``[]``: one
    network) and the tensors of the module's ``in_keys``.

    Attributes
    ----------
    in_keys, out_keys
        What the ``TensorDictModule`` reads and writes.
    param_keys
        The parameter / buffer leaves the layers read, in order.
    """

    def __init__(self, in_keys: list, out_keys: list, param_keys: list[Key], layers: list, concat_inputs: bool) -> None:
        self.in_keys = in_keys
        self.out_keys = out_keys
        self.param_keys = param_keys
        self.layers = layers
        self.concat_inputs = concat_inputs

    # -- building ---------------------------------------------------------------------------
    @classmethod
    def from_module(cls, module, prefix: Key = ()) -> StackedMLP | None:
        """The lean form of ``module``, or ``None`` if it holds anything else than a plain
        ``TensorDictModule`` over (nested) ``nn.Sequential`` / ``MLP`` of the layers listed in
        the module docstring, with one output (two after a final ``NormalParamExtractor``).

        ``prefix``: where ``module``'s parameters sit in the parameters the plan will be called
        with (e.g. ``("module", "0")`` for the head of a ``ProbabilisticActor``).
        """
        if type(module).forward is not TensorDictModule.forward:
            return None
        inner = module.module
        concat = isinstance(inner, MLP)
        if concat and inner._reshape_out:
            return None
        if len(module.in_keys) > 1 and not concat:
            return None
        keys: list[Key] = []
        layers: list = []

        def leaf(prefix: Key, name: str) -> int:
            keys.append((*prefix, name))
            return len(keys) - 1

        def walk(sub: nn.Module, prefix: Key) -> bool:
            if isinstance(sub, nn.Sequential):
                if type(sub).forward not in _SEQUENTIAL_FORWARDS or (sub is not inner and isinstance(sub, MLP)
                                                                     and sub._reshape_out):
                    return False
                return all(walk(child, (*prefix, name)) for name, child in sub.named_children())
            if type(sub) is nn.Linear:
                layers.append(_Linear(leaf(prefix, "weight"), leaf(prefix, "bias") if sub.bias is not None else None))
            elif type(sub) is nn.LayerNorm:
                if len(sub.normalized_shape) != 1:
                    return False
                affine = sub.weight is not None
                has_bias = getattr(sub, "bias", None) is not None
                layers.append(_LayerNorm(leaf(prefix, "weight") if affine else None,
                                         leaf(prefix, "bias") if has_bias else None,
                                         int(sub.normalized_shape[0]), float(sub.eps)))
            elif type(sub) is ObservationNormalizer:
                layers.append(_ObservationNorm(leaf(prefix, LOC), leaf(prefix, SCALE), sub.clip))
                leaf(prefix, COUNT)  # not read, but a parameter copy must have it
            elif type(sub) is ScaledTanh:
                layers.append(_ScaledTanh(leaf(prefix, "low"), leaf(prefix, "high")))
            elif (type(sub) in ELEMENTWISE + (NormalParamExtractor,) and not any(True for _ in sub.parameters())
                  and not list(sub.buffers())):
                layers.append(_Elementwise(sub, _INPLACE.get(type(sub))))
            else:
                return False
            return True
        if not walk(inner, (*prefix, "module")) or not layers:
            return None
        heads = [i for i, layer in enumerate(layers) if isinstance(layer, _Elementwise)
                 and isinstance(layer.module, NormalParamExtractor)]
        if heads not in ([], [len(layers) - 1]) or len(module.out_keys) != (2 if heads else 1):
            return None
        return cls(list(module.in_keys), list(module.out_keys), keys, layers, concat)

    # -- evaluation -------------------------------------------------------------------------
    def leaves(self, params: TensorDictBase, detach: bool = False) -> list[torch.Tensor]:
        """The tensors of ``params`` the layers read (detached if ``detach``)."""
        leaves = [params.get(key) for key in self.param_keys]
        return [p.detach() for p in leaves] if detach else leaves

    def __call__(self, leaves: Sequence[torch.Tensor], inputs: Sequence[torch.Tensor], stacked: bool = True) -> torch.Tensor:
        """The module's output for flat inputs.

        Parameters
        ----------
        leaves
            :meth:`leaves` of the parameters (``[T, ...]`` if ``stacked``).
        inputs
            One tensor per ``in_key``: ``[N, D]`` (shared by every stacked copy) or, all of
            them, ``[T, N, D]`` (one input per copy).
        stacked
            Whether the leaves hold ``T`` stacked copies.

        Returns
        -------
        torch.Tensor
            ``[T, N, out]`` (``[N, out]`` if not ``stacked``); a ``(loc, scale)`` pair after a
            ``NormalParamExtractor``.
        """
        if len(inputs) == 1:
            return self._run(self.layers, inputs[0], leaves, stacked, fresh=False)
        return self._run(self.layers, torch.cat(list(inputs), -1), leaves, stacked, fresh=True)

    @property
    def squashes(self) -> bool:
        """Whether the last layer is a :class:`~fsc_torchrl.modules.ScaledTanh` (see :meth:`with_pre_squash`)."""
        return isinstance(self.layers[-1], _ScaledTanh)

    def with_pre_squash(self, leaves: Sequence[torch.Tensor], inputs: Sequence[torch.Tensor],
                        stacked: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
        """``(output, u)``: as :meth:`__call__`, and ``u`` the input of the final
        :class:`~fsc_torchrl.modules.ScaledTanh` (the pre-tanh action of an actor)."""
        if not self.squashes:
            raise ValueError("the module does not end in a ScaledTanh: it has no pre-squash output")
        x = inputs[0] if len(inputs) == 1 else torch.cat(list(inputs), -1)
        pre = self._run(self.layers[:-1], x, leaves, stacked, fresh=len(inputs) > 1)
        return self.layers[-1](pre, leaves, stacked, False), pre

    def sampled(self, leaves: Sequence[torch.Tensor], inputs: Sequence[torch.Tensor | None], index: int,
                samples: torch.Tensor) -> torch.Tensor:
        """``[T, S, M, out]``: the stacked module at ``S`` samples of input ``index`` per state.

        Parameters
        ----------
        leaves
            Stacked :meth:`leaves` (``[T, ...]``).
        inputs
            One tensor ``[M, D]`` per ``in_key`` (the entry at ``index`` is ignored), shared by
            the copies and the samples.
        index
            Position in ``in_keys`` of the sampled input (e.g. the action).
        samples
            ``[S, M, D_index]``, shared by the copies.

        The first ``Linear`` of a concatenating MLP is split by input: its part for the fixed
        inputs (and the bias) is computed once per state, the sampled part once per sample. An
        :class:`~fsc_torchrl.modules.ObservationNormalizer` in front of it that covers only the
        first input (the observation) is applied to that input alone, once per state.
        """
        num_samples, num_states = samples.shape[:2]
        layers = self.layers
        norm = layers[0] if isinstance(layers[0], _ObservationNorm) else None
        at = 0 if norm is None else 1  # the first Linear
        if not (self.concat_inputs and len(layers) > at and isinstance(layers[at], _Linear)
                and (norm is None or (index != 0 and leaves[norm.loc].shape[-1] <= inputs[0].shape[-1]))):
            full = [samples if i == index else x.expand(num_samples, *x.shape) for i, x in enumerate(inputs)]
            x = torch.cat(full, -1).reshape(num_samples * num_states, -1)
            out = self._run(layers, x, leaves, True, fresh=True)
            return out.reshape(out.shape[0], num_samples, num_states, -1)
        first, rest = layers[at], layers[at + 1:]
        inputs = list(inputs)
        if norm is not None:  # the observation alone, once per state: [T, M, D_0]
            inputs[0] = norm(inputs[0], leaves, True, False)
        weight = leaves[first.weight]
        widths = [samples.shape[-1] if i == index else x.shape[-1] for i, x in enumerate(inputs)]
        starts = [sum(widths[:i]) for i in range(len(widths))]
        fixed = [i for i in range(len(inputs)) if i != index]
        fixed_weight = torch.cat([weight[..., starts[i]:starts[i] + widths[i]] for i in fixed], -1)
        fixed_inputs = [inputs[i] for i in fixed]
        if any(x.ndim == 3 for x in fixed_inputs):  # a normalised input is [T, M, D]: the others follow
            fixed_inputs = [x if x.ndim == 3 else x.expand(weight.shape[0], *x.shape) for x in fixed_inputs]
        fixed_input = torch.cat(fixed_inputs, -1) if len(fixed_inputs) > 1 else fixed_inputs[0]
        bias = None if first.bias is None else leaves[first.bias]
        per_state = linear(fixed_input, fixed_weight, bias, True)  # [T, M, H]
        sample_weight = weight[..., starts[index]:starts[index] + widths[index]]
        per_sample = torch.matmul(samples.reshape(1, num_samples * num_states, -1), sample_weight.transpose(1, 2))
        per_sample = per_sample.view(weight.shape[0], num_samples, num_states, -1)
        if torch.is_grad_enabled():
            hidden = per_sample + per_state.unsqueeze(1)
        else:
            hidden = per_sample.add_(per_state.unsqueeze(1))
        out = self._run(rest, hidden.view(weight.shape[0], num_samples * num_states, -1), leaves, True, fresh=True)
        return out.view(out.shape[0], num_samples, num_states, -1)

    @staticmethod
    def _run(layers: Sequence, x: torch.Tensor, leaves: Sequence[torch.Tensor], stacked: bool,
             fresh: bool) -> torch.Tensor:
        """Apply ``layers``; ``fresh``: ``x`` is a temporary that may be overwritten (not an input)."""
        for i, layer in enumerate(layers):
            x = layer(x, leaves, stacked, fresh or i > 0)
        return x
