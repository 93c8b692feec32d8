"""Actor and critic networks of a run, built from the env's specs and the ``network`` config.

All are TorchRL modules over TensorDicts: MLPs (``torchrl.modules.MLP``) in a
``TensorDictModule`` / ``ValueOperator`` / ``ProbabilisticActor``. With FEDG every network gets
:class:`~fsc_torchrl.modules.AppendGuideBit` in front and reads the guide-bit state. With
``network.obs_norm`` every network's MLP starts with an
:class:`~fsc_torchrl.modules.ObservationNormalizer` of the observation's features (fitted from the
warm-up frames by the trainer, :func:`~fsc_torchrl.modules.fit_observation_norm`).
"""

from __future__ import annotations

from typing import Sequence

import torch
from omegaconf import DictConfig
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import TensorSpec
from torchrl.envs.utils import ExplorationType
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator

from .. import keys
from ..modules.observation_norm import ObservationNormalizer
from ..modules.scaled_tanh import ScaledTanh

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}
ACTION_KEY = "action"


def _activation(net_cfg: DictConfig):
    try:
        return ACTIVATIONS[net_cfg.activation]
    except KeyError:
        raise ValueError(f"unknown network.activation {net_cfg.activation!r}; valid: {sorted(ACTIVATIONS)}") from None


def mlp(in_features: int, out_features: int, net_cfg: DictConfig, layer_norm: bool = False,
        normalized_features: int = 0) -> MLP:
    """``torchrl.modules.MLP`` with the config's hidden widths and activation; ``layer_norm``:
    a LayerNorm after every hidden Linear (before its activation); ``normalized_features``: an
    :class:`~fsc_torchrl.modules.ObservationNormalizer` of the input's first that many features
    in front of the first Linear (after the MLP concatenates its inputs)."""
    hidden: Sequence[int] = list(net_cfg.hidden)
    if not hidden or any(int(h) != h or h < 1 for h in hidden):
        raise ValueError(f"network.hidden must be a non-empty list of positive widths, got {hidden!r}")
    norm = dict(norm_class=nn.LayerNorm, norm_kwargs=[{"normalized_shape": int(h)} for h in hidden]) if layer_norm else {}
    net = MLP(in_features=in_features, out_features=out_features, num_cells=[int(h) for h in hidden],
              activation_class=_activation(net_cfg), **norm)
    if normalized_features:
        net.insert(0, ObservationNormalizer(normalized_features))
    return net


def _normalized(obs_dim: int, net_cfg: DictConfig) -> int:
    """Features an ObservationNormalizer covers (``network.obs_norm``: the observation's; else 0)."""
    return int(obs_dim) if net_cfg.get("obs_norm", False) else 0


def _bounds(action_spec: TensorSpec) -> tuple[torch.Tensor, torch.Tensor]:
    return action_spec.space.low, action_spec.space.high


def _state_input(obs_dim: int, guide_bits: int) -> tuple[str, int]:
    """The key and width a network reads: the observation, or it with the guide bit(s) (FEDG)."""
    return (keys.FEDG_OBSERVATION, obs_dim + guide_bits) if guide_bits else (keys.OBSERVATION, obs_dim)


def _with_guide_bit(module, guide_bits: int):
    if not guide_bits:
        return module
    from ..modules import AppendGuideBit

    return TensorDictSequential(AppendGuideBit(num_bits=guide_bits, out_key=keys.FEDG_OBSERVATION), module)


def make_actor(obs_dim: int, action_spec: TensorSpec, net_cfg: DictConfig, guide_bits: int = 0):
    """Deterministic actor ``observation -> action`` (TD3 / SD3 family)."""
    key, width = _state_input(obs_dim, guide_bits)
    low, high = _bounds(action_spec)
    net = nn.Sequential(mlp(width, action_spec.shape[-1], net_cfg, normalized_features=_normalized(obs_dim, net_cfg)),
                        ScaledTanh(low, high))
    return _with_guide_bit(TensorDictModule(net, in_keys=[key], out_keys=[ACTION_KEY]), guide_bits)


def make_qvalue(obs_dim: int, action_spec: TensorSpec, net_cfg: DictConfig, guide_bits: int = 0):
    """Critic ``(observation, action) -> state_action_value`` (``network.critic_layer_norm``:
    LayerNorm in its hidden layers)."""
    key, width = _state_input(obs_dim, guide_bits)
    critic = ValueOperator(mlp(width + action_spec.shape[-1], 1, net_cfg, bool(net_cfg.get("critic_layer_norm", False)),
                               normalized_features=_normalized(obs_dim, net_cfg)), in_keys=[key, ACTION_KEY])
    return _with_guide_bit(critic, guide_bits)


def make_stochastic_actor(obs_dim: int, action_spec: TensorSpec, net_cfg: DictConfig, *,
                          return_log_prob: bool = False) -> ProbabilisticActor:
    """TanhNormal actor (SAC, PPO): the MLP gives loc and scale, the action stays in the spec's box.

    In DETERMINISTIC exploration mode (evaluation) it returns the distribution's deterministic
    sample instead of a draw.
    """
    low, high = _bounds(action_spec)
    net = nn.Sequential(mlp(obs_dim, 2 * action_spec.shape[-1], net_cfg, normalized_features=_normalized(obs_dim, net_cfg)),
                        NormalParamExtractor())
    module = TensorDictModule(net, in_keys=[keys.OBSERVATION], out_keys=["loc", "scale"])
    return ProbabilisticActor(
        module, in_keys=["loc", "scale"], spec=action_spec, distribution_class=TanhNormal,
        distribution_kwargs={"low": low, "high": high}, return_log_prob=return_log_prob,
        default_interaction_type=ExplorationType.RANDOM,
    )


def make_state_value(obs_dim: int, net_cfg: DictConfig) -> ValueOperator:
    """State value ``observation -> state_value`` (PPO's critic)."""
    return ValueOperator(mlp(obs_dim, 1, net_cfg, normalized_features=_normalized(obs_dim, net_cfg)),
                         in_keys=[keys.OBSERVATION], out_keys=["state_value"])
