"""TorchRL transforms that turn the ``fluid_velocity`` field into a feature vector u of the state.

:class:`FieldFeatureTransform` is the shared part: it reads ``fluid_velocity`` ``[*B, C, *grid]``,
writes ``fluid_features`` ``[*B, D]`` (= ``scale`` x the features) and, with ``concat=True``,
appends them to ``observation``, so the policy sees s = (d q u) as the paper's state. It acts at
``step`` and ``reset`` (``_reset`` applies it too) and as a module on stored data (``forward``,
e.g. a replay buffer transform), and it rewrites the observation spec accordingly.

:class:`FluidFeatures` encodes with a frozen pretrained :class:`FieldAutoencoder`; the pooled
baseline lives in :mod:`fsc_torchrl.features.pooled`.

Apply it once: ``concat=True`` grows ``observation`` on every call, so do not also apply it to
data that already went through the env's transform.
"""

import abc
from pathlib import Path
from typing import Union

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import Transform

from .. import keys
from .autoencoder import FieldAutoencoder
from .pretrained import load_encoder



class FieldFeatureTransform(Transform, abc.ABC):
    """Map ``in_key`` (a field ``[*B, C, *grid]``) to ``out_key`` ``[*B, D]``; optionally append to ``observation_key``.

    Parameters
    ----------
    in_key, out_key:
        The field read and the features written.
    concat:
        Also append the features to ``observation_key`` (``[*B, obs_dim]`` -> ``[*B, obs_dim + D]``).
    observation_key:
        The state vector the features are appended to.
    scale:
        Factor on the features (the reference scales its latent by 0.1 or 0.5 in the state).
    """

    def __init__(self, in_key=keys.FLUID_VELOCITY, out_key=keys.FLUID_FEATURES, *, concat: bool = False,
                 observation_key=keys.OBSERVATION, scale: float = 1.0):
        if not (isinstance(scale, (int, float)) and scale > 0):
            raise ValueError(f"scale must be a positive number, got {scale!r}")
        in_keys, out_keys = [in_key], [out_key]
        if concat:
            in_keys.append(observation_key)
            out_keys.append(observation_key)
        super().__init__(in_keys=in_keys, out_keys=out_keys)
        self.field_key, self.features_key, self.observation_key = in_key, out_key, observation_key
        self.concat, self.scale = bool(concat), float(scale)

    # -- what subclasses define -------------------------------------------------------------------
    @abc.abstractmethod
    def features(self, field: torch.Tensor) -> torch.Tensor:
        """Fields ``[*B, C, *grid]`` (m/s) -> features ``[*B, D]`` (unscaled)."""

    @abc.abstractmethod
    def feature_dim(self, field_shape: tuple) -> int:
        """D for fields of shape ``(C, *grid)``; ValueError if such fields are not supported."""

    # -- TorchRL hooks --------------------------------------------------------------------------
    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        field = next_tensordict.get(self.field_key, None)
        if field is None:
            if self.missing_tolerance:
                return next_tensordict
            raise KeyError(f"{type(self).__name__}: {self.field_key!r} not found in {sorted(next_tensordict.keys())}")
        with torch.no_grad():
            feats = (self.features(field) * self.scale).to(torch.float32)
        next_tensordict.set(self.features_key, feats)
        if self.concat:
            obs = next_tensordict.get(self.observation_key)
            next_tensordict.set(self.observation_key, torch.cat([obs, feats.to(obs.dtype)], dim=-1))
        return next_tensordict

    forward = _call  # on stored data (replay buffers) as in the env

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        if self.field_key not in observation_spec.keys(True):
            raise KeyError(f"{type(self).__name__} needs {self.field_key!r} in the observation spec; "
                           f"have {sorted(map(str, observation_spec.keys(True, True)))}")
        field_spec = observation_spec[self.field_key]
        batch = tuple(observation_spec.shape)
        dim = self.feature_dim(tuple(field_spec.shape[len(batch):]))
        observation_spec[self.features_key] = Unbounded(shape=(*batch, dim), dtype=torch.float32,
                                                        device=field_spec.device)
        if self.concat:
            obs = observation_spec[self.observation_key]
            observation_spec[self.observation_key] = Unbounded(
                shape=(*obs.shape[:-1], obs.shape[-1] + dim), dtype=obs.dtype, device=obs.device)
        return observation_spec

    def __repr__(self) -> str:
        return (f"{type(self).__name__}({self.field_key!r} -> {self.features_key!r}, scale={self.scale}, "
                f"concat={self.concat})")


class FluidFeatures(FieldFeatureTransform):
    """The pretrained autoencoder's latent of ``fluid_velocity`` as ``fluid_features`` ``[*B, latent]``.

    ``encoder``: a :class:`FieldAutoencoder`, a checkpoint path, or a task family / env name
    (:func:`load_encoder` at ``quality``). The encoder is frozen (no gradient, eval mode even when
    the env is put in train mode) and follows the field to its device. Other arguments: see
    :class:`FieldFeatureTransform`.
    """

    def __init__(self, encoder: Union[FieldAutoencoder, str, Path], quality: str = "paper", **kwargs):
        super().__init__(**kwargs)
        if not isinstance(encoder, FieldAutoencoder):
            encoder = load_encoder(encoder, quality=quality)
        self.encoder = encoder.eval().requires_grad_(False)

    def train(self, mode: bool = True):
        super().train(mode)
        self.encoder.eval()  # frozen: BatchNorm must keep its statistics
        return self

    def feature_dim(self, field_shape: tuple) -> int:
        if tuple(field_shape) != self.encoder.field_shape:
            raise ValueError(f"the encoder takes fields {self.encoder.field_shape} but {self.field_key!r} has "
                             f"shape {tuple(field_shape)} (an encoder of another env quality?)")
        return self.encoder.latent_dim

    def features(self, field: torch.Tensor) -> torch.Tensor:
        if self.encoder.scale.device != field.device:
            self.encoder.to(field.device)
        return self.encoder.encode(field)
