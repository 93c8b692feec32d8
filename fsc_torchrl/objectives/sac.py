"""TorchRL's SAC loss with the :class:`~fsc_torchrl.objectives.stacked_mlp.StackedMLP` forward pass."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import ProbabilisticTensorDictModule, TensorDictModule
from torchrl.objectives import SACLoss
from torchrl.objectives.sac import compute_rsample_log_prob
from torchrl.objectives.utils import distance_loss

from .stacked_mlp import cached_leaves, flat_inputs, StackedMLP

#: where the Gaussian head's parameters sit in a ProbabilisticActor's parameters
HEAD_PREFIX = ("module", "0")


class FastSACLoss(SACLoss):
    """:class:`torchrl.objectives.SACLoss` (same constructor, keys, parameter names and state
    dict) whose SAC-v2 losses run MLP networks through
    :class:`~fsc_torchrl.objectives.stacked_mlp.StackedMLP` instead of TorchRL's parameter
    swapping and ``vmap``.

    Why a subclass: SACLoss itself spends a large share of an update at the cpu preset in
    TensorDict / vmap work (figures: docs/design/measurements.md). The distribution
    is the actor's own (its ``distribution_class`` and ``distribution_kwargs``), sampled with
    TorchRL's ``compute_rsample_log_prob``, so the random draws and the math are SACLoss's.
    Applies to a ``ProbabilisticActor`` of a ``TensorDictModule`` head (MLP +
    ``NormalParamExtractor``) and a probabilistic module, and to MLP critics; anything else, SAC
    v1 (a value network) and ``skip_done_states`` keep SACLoss's code.

    Keyword Args:
        fast_path: use :class:`StackedMLP` where it applies (default True). The attribute of the
            same name can be switched at any time; :attr:`fast_path_active` tells which path runs.
        **kwargs: as :class:`~torchrl.objectives.SACLoss`.
    """

    def __init__(self, actor_network, qvalue_network, *args, fast_path: bool = True, **kwargs) -> None:
        super().__init__(actor_network, qvalue_network, *args, **kwargs)
        self.fast_path = bool(fast_path)
        self._fast_head, self._sampler = self._understood_actor(self.actor_network)
        self._fast_critic = StackedMLP.from_module(self.qvalue_network)

    @staticmethod
    def _understood_actor(actor) -> tuple[StackedMLP | None, ProbabilisticTensorDictModule | None]:
        modules = getattr(actor, "module", None)
        if not isinstance(modules, torch.nn.ModuleList) or len(modules) != 2:
            return None, None
        head, sampler = modules
        if not isinstance(head, TensorDictModule) or type(sampler).get_dist is not ProbabilisticTensorDictModule.get_dist:
            return None, None
        plan = StackedMLP.from_module(head, prefix=HEAD_PREFIX)
        if plan is None or list(sampler.in_keys) != plan.out_keys:
            return None, None
        return plan, sampler

    @property
    def fast_path_active(self) -> bool:
        """Whether :class:`StackedMLP` runs: ``fast_path`` is set, SAC v2 without
        ``skip_done_states``, both networks understood and the critic reads the action."""
        return (self.fast_path and self._version == 2 and not self.skip_done_states and self._fast_head is not None
                and self._fast_critic is not None and self.tensor_keys.action in self._fast_critic.in_keys
                and list(self._sampler.out_keys)[:1] == [self.tensor_keys.action])

    def _distribution(self, states: TensorDictBase) -> torch.distributions.Distribution:
        """The actor's action distribution at ``states`` (current parameters)."""
        head = self._fast_head
        outputs = head(cached_leaves(self, head, "actor_network_params"), flat_inputs(states, head.in_keys), stacked=False)
        batch = states.batch_size
        params = {key: out.view(*batch, out.shape[-1]) for key, out in zip(head.out_keys, outputs)}
        kwargs = {(dist_key[-1] if isinstance(dist_key, tuple) else dist_key): params[in_key]
                  for dist_key, in_key in zip(self._sampler.dist_keys, self._sampler.in_keys)}
        return self._sampler.distribution_class(**kwargs, **self._sampler.distribution_kwargs)

    def _twin_q(self, states: TensorDictBase, action: torch.Tensor | None, params_name: str,
                detach: bool = False) -> torch.Tensor:
        """``[2, *batch]``: the critics at ``states`` and ``action`` (None: the rows' action)."""
        critic = self._fast_critic
        keys = critic.in_keys
        inputs = flat_inputs(states, [k for k in keys if action is None or k != self.tensor_keys.action])
        if action is not None:
            inputs.insert(keys.index(self.tensor_keys.action), action.reshape(-1, action.shape[-1]))
        q = critic(cached_leaves(self, critic, params_name, detach=detach), inputs)
        return q.view(q.shape[0], *states.batch_size)

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        if not self.fast_path_active:
            return super().actor_loss(tensordict)
        weights = self._maybe_get_priority_weight(tensordict)
        action, log_prob = compute_rsample_log_prob(self._distribution(tensordict))
        min_q = self._twin_q(tensordict, action, "qvalue_network_params", detach=True).min(0)[0]
        loss_actor = self._reduce_loss(self._alpha * log_prob - min_q, tensordict=tensordict, weights=weights)
        return loss_actor, {"log_prob": log_prob.detach()}

    def _compute_target_v2(self, tensordict: TensorDictBase) -> torch.Tensor:
        if not self.fast_path_active:
            return super()._compute_target_v2(tensordict)
        tensordict = tensordict.clone(False)
        with torch.no_grad():
            next_states = tensordict.get("next")
            next_action, next_log_prob = compute_rsample_log_prob(self._distribution(next_states))
            next_q = self._twin_q(next_states, next_action, "target_qvalue_network_params")
            next_state_value = (next_q - self._alpha * next_log_prob).min(0)[0]
            tensordict.set(("next", self.value_estimator.tensor_keys.value), next_state_value.unsqueeze(-1))
            return self.value_estimator.value_estimate(tensordict).squeeze(-1)

    def qvalue_v2_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        if not self.fast_path_active:
            return super().qvalue_v2_loss(tensordict)
        weights = self._maybe_get_priority_weight(tensordict)
        target_value = self._compute_target_v2(tensordict)
        pred_val = self._twin_q(tensordict, None, "qvalue_network_params")
        td_error = abs(pred_val - target_value)
        loss_qval = distance_loss(pred_val, target_value.expand_as(pred_val), loss_function=self.loss_function).sum(0)
        loss_qval = self._reduce_loss(loss_qval, tensordict=tensordict, weights=weights)
        return loss_qval, {"td_error": td_error.detach().max(0)[0]}
