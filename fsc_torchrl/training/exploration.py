"""Exploration noise of the deterministic actors (``exploration`` group): pink (the paper's
default, :class:`~fsc_torchrl.modules.PinkNoiseModule`), white (TorchRL's
``AdditiveGaussianModule``) or Ornstein-Uhlenbeck (TorchRL's ``OrnsteinUhlenbeckProcessModule``).

Every kind adds noise only in RANDOM exploration mode (collection), never in evaluation, and
projects the action back onto the spec. ``sigma`` is a fraction of the action half-range.
"""

from __future__ import annotations

from typing import Optional

from omegaconf import DictConfig
from tensordict.nn import TensorDictModuleBase
from torchrl.data import TensorSpec
from torchrl.modules import AdditiveGaussianModule, OrnsteinUhlenbeckProcessModule

from .config import EXPLORATIONS

#: the shortest noise sequence PinkNoiseModule accepts
MIN_SEQUENCE = 2


def action_half_range(action_spec: TensorSpec) -> float:
    return float(((action_spec.space.high - action_spec.space.low) / 2).max())


def make_exploration(exploration_cfg: DictConfig, action_spec: TensorSpec, episode_length: int,
                     seed: Optional[int] = None) -> TensorDictModuleBase:
    """The noise module of ``exploration_cfg`` for actions of ``action_spec`` (unbatched)."""
    kind = exploration_cfg.kind
    sigma = float(exploration_cfg.sigma) * action_half_range(action_spec)
    if kind == "pink":
        from ..modules import PinkNoiseModule

        # one sequence per env and episode: as long as an episode
        return PinkNoiseModule(action_spec, sigma=sigma, beta=float(exploration_cfg.beta),
                               seq_len=max(int(episode_length), MIN_SEQUENCE), seed=seed)
    if kind == "white":
        # constant sigma: no annealing (sigma_init == sigma_end)
        return AdditiveGaussianModule(action_spec, sigma_init=sigma, sigma_end=sigma, annealing_num_steps=1)
    if kind == "ou":
        return OrnsteinUhlenbeckProcessModule(action_spec, eps_init=1.0, eps_end=1.0, theta=float(exploration_cfg.theta),
                                              sigma=sigma, dt=float(exploration_cfg.dt))
    raise ValueError(f"unknown exploration {kind!r}; valid: {list(EXPLORATIONS)}")
