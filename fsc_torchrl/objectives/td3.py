"""TorchRL's TD3 loss with the :class:`~fsc_torchrl.objectives.stacked_mlp.StackedMLP` forward pass."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import NestedKey, TensorDictBase
from torchrl.objectives import TD3Loss
from torchrl.objectives.utils import distance_loss

from .action_penalty import diagnostics, penalty, pretanh_from_action
from .behaviour_cloning import DEMONSTRATION_KEY, bc_term, check_weight, demonstration_flags
from .stacked_mlp import cached_leaves, flat_inputs, StackedMLP


class FastTD3Loss(TD3Loss):
    """:class:`torchrl.objectives.TD3Loss` (same constructor, keys, value estimators, parameter
    names and state dict) whose :meth:`actor_loss` and :meth:`value_loss` run MLP networks
    through :class:`~fsc_torchrl.objectives.stacked_mlp.StackedMLP` instead of TorchRL's
    parameter swapping and ``vmap``.

    Why a subclass: TD3Loss itself spends about half of an update at the cpu preset in
    TensorDict / vmap work (figures: docs/design/measurements.md). The math, the
    random draws (``torch.randn_like(action)`` first, as TD3Loss) and the outputs are TD3Loss's;
    networks :class:`StackedMLP` does not understand keep TD3Loss's code.

    Keyword Args:
        fast_path: use :class:`StackedMLP` where it applies (default True). The attribute of the
            same name can be switched at any time; :attr:`fast_path_active` tells which path runs.
        pretanh_penalty: ``λ >= 0`` of the pre-tanh action penalty
            (:mod:`~fsc_torchrl.objectives.action_penalty`): the actor loss gains
            ``λ · mean|Q_1| · mean(max(|u| - pretanh_limit, 0)²)``. Default 0 (TD3Loss's actor loss).
        pretanh_limit: ``|u|`` below which the penalty is zero. Default 0 (quadratic in ``u``).
        bc_weight: ``λ >= 0`` of behaviour cloning on demonstration rows
            (:mod:`~fsc_torchrl.objectives.behaviour_cloning`): the actor loss gains
            ``λ · mean|Q_1| · d · f · mean_a (π(s) - a)²`` on rows whose ``demonstration`` flag
            ``d`` is set. Default 0 (off; the rows need no flag then).
        bc_q_filter: ``f = [Q_1(s, a) > Q_1(s, π(s))]`` (default True); False: ``f = 1``.
        **kwargs: as :class:`~torchrl.objectives.TD3Loss`.
    """

    @dataclass
    class _AcceptedKeys(TD3Loss._AcceptedKeys):
        """TD3Loss's keys plus ``demonstration``, the rows' demonstration flag (read with
        ``bc_weight > 0``). Defaults to ``"demonstration"``."""

        demonstration: NestedKey = DEMONSTRATION_KEY

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys

    def __init__(self, actor_network, qvalue_network, *, fast_path: bool = True, pretanh_penalty: float = 0.0,
                 pretanh_limit: float = 0.0, bc_weight: float = 0.0, bc_q_filter: bool = True, **kwargs) -> None:
        bc_weight = check_weight(bc_weight)
        if not pretanh_penalty >= 0:
            raise ValueError(f"pretanh_penalty must be >= 0, got {pretanh_penalty!r}")
        if not pretanh_limit >= 0:
            raise ValueError(f"pretanh_limit must be >= 0, got {pretanh_limit!r}")
        super().__init__(actor_network, qvalue_network, **kwargs)
        self.pretanh_penalty = float(pretanh_penalty)
        self.pretanh_limit = float(pretanh_limit)
        self.bc_weight, self.bc_q_filter = bc_weight, bool(bc_q_filter)
        self.fast_path = bool(fast_path)
        self._fast_actor = StackedMLP.from_module(self.actor_network)
        self._fast_critic = StackedMLP.from_module(self.qvalue_network)

    @property
    def fast_path_active(self) -> bool:
        """Whether :class:`StackedMLP` runs: ``fast_path`` is set, both networks are understood,
        the actor writes the action and the critic reads it."""
        actor, critic = self._fast_actor, self._fast_critic
        action = self.tensor_keys.action
        return (self.fast_path and actor is not None and critic is not None and actor.out_keys == [action]
                and action in critic.in_keys and self.actor_network_params.batch_dims == 0)

    def _critic_inputs(self, tensordict: TensorDictBase, action: torch.Tensor) -> list[torch.Tensor]:
        keys = self._fast_critic.in_keys
        others = flat_inputs(tensordict, [k for k in keys if k != self.tensor_keys.action])
        return [action if key == self.tensor_keys.action else others.pop(0) for key in keys]

    def _per_sample_actor_loss(self, tensordict: TensorDictBase, q_first: torch.Tensor, action: torch.Tensor,
                               pre: torch.Tensor, q_demo) -> tuple[torch.Tensor, dict]:
        """``-Q_1(s, π(s))`` per row plus the pre-tanh penalty and the cloning term where they are
        on, and the cloning diagnostics (``q_demo``: a callable giving ``Q_1(s, a)`` of the rows,
        called only with the Q-filter). Shared by the lean and the vmap path."""
        per_sample = -q_first
        if self.pretanh_penalty > 0:
            per_sample = per_sample + penalty(q_first, pre, self.pretanh_penalty, self.pretanh_limit)
        if not self.bc_weight > 0:
            return per_sample, {}
        with torch.no_grad():
            q_demo = q_demo() if self.bc_q_filter else None
        term, extra = bc_term(q_first, action, tensordict.get(self.tensor_keys.action),
                              demonstration_flags(tensordict, self.tensor_keys.demonstration), self.bc_weight, q_demo)
        return per_sample + term, extra

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        if not self.fast_path_active:
            if self.pretanh_penalty > 0 or self.bc_weight > 0:
                return self._vmap_actor_loss_with_extras(tensordict)
            return super().actor_loss(tensordict)
        weights = self._maybe_get_priority_weight(tensordict)
        actor, critic = self._fast_actor, self._fast_critic
        leaves, obs = cached_leaves(self, actor, "actor_network_params"), flat_inputs(tensordict, actor.in_keys)
        if actor.squashes:
            action, pre = actor.with_pre_squash(leaves, obs, stacked=False)
        else:
            action = actor(leaves, obs, stacked=False)
            pre = pretanh_from_action(action, self.min_action, self.max_action)
        inputs = self._critic_inputs(tensordict, action)
        batch = tensordict.batch_size
        # the loss reads critic 0 only: the others run without gradient, for the metadata
        q_first = critic(cached_leaves(self, critic, "qvalue_network_params", detach=True, index=0), inputs,
                         stacked=False).view(batch)
        with torch.no_grad():
            q_others = critic(cached_leaves(self, critic, "qvalue_network_params", detach=True, index=slice(1, None)),
                              inputs).view(self.num_qvalue_nets - 1, *batch)
        pre = pre.view(*batch, -1)
        per_sample, extra = self._per_sample_actor_loss(
            tensordict, q_first, action.view(*batch, -1), pre,
            lambda: critic(cached_leaves(self, critic, "qvalue_network_params", detach=True, index=0),
                           flat_inputs(tensordict, critic.in_keys), stacked=False).view(batch))
        loss_actor = self._reduce_loss(per_sample, tensordict=tensordict, weights=weights)
        return loss_actor, {"state_action_value_actor": torch.cat([q_first.detach().unsqueeze(0), q_others]),
                            **diagnostics(pre), **extra}

    def _vmap_actor_loss_with_extras(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """TD3Loss's actor loss (networks the lean path does not read) plus the pre-tanh penalty
        (``u`` recovered from the action) and behaviour cloning."""
        weights = self._maybe_get_priority_weight(tensordict)
        td = tensordict.select(*self.actor_network.in_keys, strict=False)
        with self.actor_network_params.to_module(self.actor_network, preserve_module_state=False):
            td = self.actor_network(td)
        action = td.get(self.tensor_keys.action)
        critic_td = td.select(*self.qvalue_network.in_keys, strict=False).expand(self.num_qvalue_nets, *td.batch_size)
        q = self._vmap_qvalue_network00(critic_td, self._cached_detach_qvalue_network_params).get(
            self.tensor_keys.state_action_value).squeeze(-1)
        pre = pretanh_from_action(action, self.min_action, self.max_action)
        def q_demo():
            rows = tensordict.select(*self.qvalue_network.in_keys, strict=False).expand(self.num_qvalue_nets,
                                                                                       *tensordict.batch_size)
            return self._vmap_qvalue_network00(rows, self._cached_detach_qvalue_network_params).get(
                self.tensor_keys.state_action_value).squeeze(-1)[0]

        per_sample, extra = self._per_sample_actor_loss(tensordict, q[0], action, pre, q_demo)
        loss_actor = self._reduce_loss(per_sample, tensordict=tensordict, weights=weights)
        return loss_actor, {"state_action_value_actor": q.detach(), **diagnostics(pre), **extra}

    def value_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        if not self.fast_path_active:
            return super().value_loss(tensordict)
        weights = self._maybe_get_priority_weight(tensordict)
        tensordict = tensordict.clone(False)
        batch = tensordict.batch_size
        actor, critic = self._fast_actor, self._fast_critic
        act = tensordict.get(self.tensor_keys.action)
        noise = (torch.randn_like(act) * self.policy_noise).clamp(-self.noise_clip, self.noise_clip)
        with torch.no_grad():
            next_td = tensordict.get("next")
            next_action = actor(cached_leaves(self, actor, "target_actor_network_params"), flat_inputs(next_td, actor.in_keys),
                                stacked=False)
            next_action = (next_action + noise.reshape(next_action.shape)).clamp(self.min_action, self.max_action)
            next_q = critic(cached_leaves(self, critic, "target_qvalue_network_params"), self._critic_inputs(next_td, next_action))
            next_target_qvalue = next_q.view(self.num_qvalue_nets, *batch).min(0)[0]
        tensordict.set(("next", self.tensor_keys.state_action_value), next_target_qvalue.unsqueeze(-1))
        current_qvalue = critic(cached_leaves(self, critic, "qvalue_network_params"), flat_inputs(tensordict, critic.in_keys))
        current_qvalue = current_qvalue.view(self.num_qvalue_nets, *batch)
        target_value = self.value_estimator.value_estimate(tensordict).squeeze(-1)
        loss_qval = distance_loss(current_qvalue, target_value.expand_as(current_qvalue),
                                  loss_function=self.loss_function).sum(0)
        metadata = {
            "td_error": (current_qvalue - target_value).pow(2),
            "next_state_value": next_target_qvalue.detach(),
            "pred_value": current_qvalue.detach(),
            "target_value": target_value.detach(),
        }
        return self._reduce_loss(loss_qval, tensordict=tensordict, weights=weights), metadata
