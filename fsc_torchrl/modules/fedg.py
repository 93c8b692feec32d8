r"""Fluid Effective Domain Guidance (FEDG, paper §4, Algorithm 1): the guide-bit policy.

One network serves both the task policy and the guide: :math:`\pi(s) = \pi_{FEDG}(s, 0)`,
:math:`\pi_\Omega(s) = \pi_{FEDG}(s, 1)`. The *guide bit* is an extra input of the actor **and**
the critic (so the critics of D and D_Ω rows are the same weights too).

* :class:`AppendGuideBit` concatenates the bit to the observation; put it first in the actor
  and in the critic (``TensorDictSequential(AppendGuideBit(), mlp_module)``), which then read
  ``observation`` and ``guide_bit``.
* :class:`FEDGGuideSelector` is the collection-time rule of Algorithm 1: where the sub-goal is
  *not* reached at the current state, ``r_Ω(s) = 0``, the guide acts with probability
  ``guide_prob`` (a fresh coin per env and step, as the authors' code); where it is reached,
  ``r_Ω(s) ≠ 0``, the task policy acts. It writes ``guide_bit`` (read by the actor) and
  ``guide_active``; outside ``RANDOM`` exploration mode (evaluation) the bit is always 0, i.e. π.

``r_Ω(s)`` is read at the *current* state (root ``"subgoal_reward"``, the env's observation of
the state the action is taken in), not at the next one.
"""

from __future__ import annotations

import torch
from tensordict import NestedKey, TensorDictBase
from tensordict.nn import TensorDictModuleBase

from torchrl.envs.utils import exploration_type, ExplorationType

from .. import keys
from ..keys import subgoal_reached
from .seeded import GeneratorPickling

#: the paper's guiding probability
DEFAULT_GUIDE_PROB = 0.3


class AppendGuideBit(TensorDictModuleBase):
    """``out = cat([observation, guide_bit · 1_{num_bits}], -1)``: the FEDG input of actor and critic.

    Keyword Args:
        in_key: the observation. Default ``"observation"``.
        guide_bit_key: the bit (``[*batch, 1]``, 0 or 1). Default ``"guide_bit"``.
        out_key: the augmented observation. Default ``"fedg_observation"``.
        num_bits: copies of the bit appended (the authors append 2). Default 1 (the paper's
            "additional bit").
    """

    def __init__(
        self,
        *,
        in_key: NestedKey = keys.OBSERVATION,
        guide_bit_key: NestedKey = keys.GUIDE_BIT,
        out_key: NestedKey = keys.FEDG_OBSERVATION,
        num_bits: int = 1,
    ) -> None:
        if int(num_bits) != num_bits or num_bits < 1:
            raise ValueError(f"num_bits must be an integer >= 1, got {num_bits!r}")
        super().__init__()
        self.in_keys = [in_key, guide_bit_key]
        self.out_keys = [out_key]
        self.num_bits = int(num_bits)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        obs_key, bit_key = self.in_keys
        bit = tensordict.get(bit_key, None)
        if bit is None:
            raise ValueError(
                f"no {bit_key!r} entry: the FEDG actor/critic needs the guide bit (0: task policy, "
                "1: guide); collect with FEDGGuideSelector and store rows with FEDGRouter"
            )
        obs = tensordict.get(obs_key)
        bits = bit.to(obs.dtype).reshape(*obs.shape[:-1], 1).expand(*obs.shape[:-1], self.num_bits)
        tensordict.set(self.out_keys[0], torch.cat([obs, bits], -1))
        return tensordict


class FEDGGuideSelector(GeneratorPickling, TensorDictModuleBase):
    """Collection-time guide selection of FEDG, wrapped around the guide-bit actor.

    Args:
        actor: the FEDG actor (reads ``guide_bit``, e.g. through :class:`AppendGuideBit`); for
            SD3 a :class:`~fsc_torchrl.objectives.TwinActorPolicy` over such networks.
        guide_prob: probability that the guide acts at a state outside Ω. Default 0.3.

    Keyword Args:
        subgoal_reward_key: ``r_Ω(s)`` at the current state. Default ``"subgoal_reward"``.
        guide_bit_key, guide_active_key: written entries (``[*batch, 1]``: float bit, bool).
        subgoal_atol: ``r_Ω(s)`` counts as reached where ``|r_Ω(s)| > subgoal_atol``.
        seed: seed of the coin flips (None: drawn from torch's global RNG).

    Add exploration noise after it: ``TensorDictSequential(FEDGGuideSelector(actor), PinkNoiseModule(...))``.
    """

    def __init__(
        self,
        actor: TensorDictModuleBase,
        guide_prob: float = DEFAULT_GUIDE_PROB,
        *,
        subgoal_reward_key: NestedKey = keys.SUBGOAL_REWARD,
        guide_bit_key: NestedKey = keys.GUIDE_BIT,
        guide_active_key: NestedKey = keys.GUIDE_ACTIVE,
        subgoal_atol: float = 0.0,
        seed: int | None = None,
    ) -> None:
        if not 0.0 <= guide_prob <= 1.0:
            raise ValueError(f"guide_prob must be in [0, 1], got {guide_prob!r}")
        if not subgoal_atol >= 0:
            raise ValueError(f"subgoal_atol must be >= 0, got {subgoal_atol!r}")
        super().__init__()
        self.actor = actor
        self.guide_prob = float(guide_prob)
        self.subgoal_reward_key = subgoal_reward_key
        self.guide_bit_key = guide_bit_key
        self.guide_active_key = guide_active_key
        self.subgoal_atol = float(subgoal_atol)
        self.in_keys = list(dict.fromkeys([subgoal_reward_key, *[k for k in actor.in_keys if k != guide_bit_key]]))
        self.out_keys = list(dict.fromkeys([*actor.out_keys, guide_bit_key, guide_active_key]))
        self.generator = torch.Generator()
        self.generator.manual_seed(int(torch.randint(2**62, ()).item()) if seed is None else int(seed))

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        subgoal = tensordict.get(self.subgoal_reward_key, None)
        if subgoal is None:
            raise ValueError(f"no {self.subgoal_reward_key!r} entry: FEDG needs r_Omega(s) of the current state")
        shape = (*tensordict.batch_size, 1)
        subgoal = subgoal.reshape(shape)
        if exploration_type() in (ExplorationType.RANDOM, None):
            coin = torch.rand(shape, generator=self.generator).to(subgoal.device) < self.guide_prob
            use_guide = coin & ~subgoal_reached(subgoal, self.subgoal_atol)
        else:  # evaluation: the task policy only
            use_guide = torch.zeros(shape, dtype=torch.bool, device=subgoal.device)
        tensordict.set(self.guide_active_key, use_guide)
        tensordict.set(self.guide_bit_key, use_guide.to(torch.get_default_dtype()))
        return self.actor(tensordict)
