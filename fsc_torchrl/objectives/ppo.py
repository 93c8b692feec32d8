"""TorchRL's clipped PPO loss with the :class:`~fsc_torchrl.objectives.stacked_mlp.StackedMLP` forward pass."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import dispatch
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.utils import _clip_value_loss, distance_loss

from .sac import FastSACLoss
from .stacked_mlp import cached_leaves, flat_inputs, StackedMLP


def _unflatten(x: torch.Tensor, batch: torch.Size) -> torch.Tensor:
    """``[N, D]`` -> ``[*batch, D]`` (no view node in the graph when ``batch`` is ``[N]``)."""
    return x if len(batch) == 1 else x.view(*batch, x.shape[-1])


class FastClipPPOLoss(ClipPPOLoss):
    """:class:`torchrl.objectives.ClipPPOLoss` (same constructor, keys, parameter names, state
    dict, output entries and random draws) whose forward runs MLP networks through
    :class:`~fsc_torchrl.objectives.stacked_mlp.StackedMLP` instead of TorchRL's parameter
    swapping and TensorDict modules.

    Why a subclass: one PPO minibatch step (64 rows) with ClipPPOLoss costs 1.45x the same math
    in plain PyTorch at the cpu preset (one thread), the difference being TensorDict work:
    ``to_module`` for the actor and the critic, the probabilistic module's ``get_dist``, the
    input and output TensorDicts (``clone``, ``named_apply``). This forward reads the input's
    tensors once, computes the actor head (``loc``, ``scale``) and the critic as plain tensor
    operations over the loss's own parameters, builds the actor's distribution from its
    ``distribution_class`` / ``distribution_kwargs``, and then follows ClipPPOLoss.forward line
    by line (advantage standardisation, clipped surrogate, ESS, ``clip_fraction``,
    ``kl_approx``, TorchRL's entropy estimate, the critic loss with its coefficient and optional
    value clipping, explained variance, masked reductions).

    Applies to a ``ProbabilisticActor`` of a ``TensorDictModule`` head (MLP +
    ``NormalParamExtractor``) and a probabilistic module, and to an MLP critic, when the
    advantage is in the input. Anything else (no advantage: the value estimator runs in the
    loss; ``delay_actor``, ``advantage_norm``, ``max_importance_ratio``, ``separate_losses``,
    composite actions, a non-functional loss) keeps ClipPPOLoss's code.

    Keyword Args:
        fast_path: use :class:`StackedMLP` where it applies (default True). The attribute of the
            same name can be switched at any time; :attr:`fast_path_active` tells whether it can
            run (it runs when, in addition, the input holds the advantage).
        **kwargs: as :class:`~torchrl.objectives.ClipPPOLoss`.
    """

    def __init__(self, actor_network, critic_network=None, *args, fast_path: bool = True, **kwargs) -> None:
        super().__init__(actor_network, critic_network, *args, **kwargs)
        self.fast_path = bool(fast_path)
        self._fast_head, self._sampler = FastSACLoss._understood_actor(self.actor_network)
        self._fast_critic = None if self.critic_network is None else StackedMLP.from_module(self.critic_network)

    @property
    def fast_path_active(self) -> bool:
        """Whether :class:`StackedMLP` can run: ``fast_path`` is set, the loss is functional
        without the options listed in the class docstring, both networks are understood and
        write the keys the loss reads."""
        keys = self.tensor_keys
        return (self.fast_path and self.functional and not self.delay_actor and not self.separate_losses
                and self.advantage_norm is None and self.max_importance_ratio is None
                and self._fast_head is not None and self._fast_critic is not None and self._has_critic
                and not isinstance(keys.sample_log_prob, list) and not isinstance(keys.action, list)
                and list(self._sampler.out_keys)[:1] == [keys.action]
                and self._fast_critic.out_keys == [keys.value])

    def _distribution(self, tensordict: TensorDictBase) -> torch.distributions.Distribution:
        """The actor's action distribution at the states of ``tensordict`` (current parameters)."""
        head = self._fast_head
        outputs = head(cached_leaves(self, head, "actor_network_params"), flat_inputs(tensordict, head.in_keys),
                       stacked=False)
        params = dict(zip(head.out_keys, (_unflatten(out, tensordict.batch_size) for out in outputs)))
        kwargs = {(dist_key[-1] if isinstance(dist_key, tuple) else dist_key): params[in_key]
                  for dist_key, in_key in zip(self._sampler.dist_keys, self._sampler.in_keys)}
        return self._sampler.distribution_class(**kwargs, **self._sampler.distribution_kwargs)

    def _state_value(self, tensordict: TensorDictBase) -> torch.Tensor:
        """``[*batch, 1]``: the critic at the states of ``tensordict``."""
        critic = self._fast_critic
        value = critic(cached_leaves(self, critic, "critic_network_params"), flat_inputs(tensordict, critic.in_keys),
                       stacked=False)
        return _unflatten(value, tensordict.batch_size)

    def _fast_loss_critic(self, tensordict: TensorDictBase) -> tuple:
        """:meth:`loss_critic` with the lean critic."""
        target_return = tensordict.get(self.tensor_keys.value_target, None)
        if target_return is None:
            raise KeyError(f"the key {self.tensor_keys.value_target} was not found in the input tensordict.")
        old_state_value = None
        if self.clip_value:
            old_state_value = tensordict.get(self.tensor_keys.value, None)
            if old_state_value is None:
                raise KeyError(f"clip_value is set to {self.clip_value}, but the key {self.tensor_keys.value} "
                               "was not found in the input tensordict.")
        state_value = self._state_value(tensordict)
        target_return, state_value, old_state_value = self._critic_loss_inputs(target_return, state_value,
                                                                               old_state_value)
        loss_value = distance_loss(target_return, state_value, loss_function=self.loss_critic_type)
        clip_fraction = None
        if self.clip_value:
            loss_value, clip_fraction = _clip_value_loss(old_state_value, state_value, self.clip_value, target_return,
                                                         loss_value, self.loss_critic_type)
        explained_variance = None
        if self.log_explained_variance:
            with torch.no_grad():
                tgt, pred = target_return.detach(), state_value.detach()
                eps = torch.finfo(tgt.dtype).eps
                resid = torch.var(tgt - pred, correction=0, dim=0)
                total = torch.var(tgt, correction=0, dim=0)
                explained_variance = 1.0 - resid / (total + eps)
        return self.critic_coeff * loss_value, clip_fraction, explained_variance

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        advantage = tensordict.get(self.tensor_keys.advantage, None)
        if advantage is None or not self.fast_path_active:
            return super().forward(tensordict)
        advantage = self._maybe_normalize_advantage(advantage, tensordict, update_norm=False)
        adv_shape = advantage.shape[:-1]
        prev_log_prob = tensordict.get(self.tensor_keys.sample_log_prob, None)
        if prev_log_prob is None:
            raise KeyError(f"Couldn't find the log-prob {self.tensor_keys.sample_log_prob} in the input data.")
        if prev_log_prob.requires_grad:
            raise RuntimeError(f"tensordict stored {self.tensor_keys.sample_log_prob} requires grad.")
        action = tensordict.get(self.tensor_keys.action)
        if action.requires_grad:
            raise RuntimeError(f"tensordict stored {self.tensor_keys.action} requires grad.")
        dist = self._distribution(tensordict)
        log_prob = dist.log_prob(action)
        log_weight = (log_prob - prev_log_prob).unsqueeze(-1)
        kl_approx = (prev_log_prob - log_prob).unsqueeze(-1)
        if advantage.shape != log_weight.shape:  # per-token weights or a malformed advantage: TorchRL's checks
            return super().forward(tensordict)
        with torch.no_grad():  # ESS for logging, as ClipPPOLoss
            lw = log_weight.squeeze(-1)
            ess = (2 * lw.logsumexp(0) - (2 * lw).logsumexp(0)).exp()
            batch = log_weight.shape[0]
        ratio = log_weight.exp()
        gain1 = ratio * advantage
        log_weight_clip = log_weight.clamp(*self._clip_bounds)
        clip_fraction = (log_weight_clip != log_weight).to(log_weight.dtype).mean()
        gain2 = log_weight_clip.exp() * advantage
        # ClipPPOLoss: stack([gain1, gain2]).min(-1); where both are equal (ratio inside the clip
        # range) so are their gradients, so minimum's even split of a tie gives the same gradient
        gain = torch.minimum(gain1, gain2)

        def reduce(value: torch.Tensor) -> torch.Tensor:
            return self._reduce_loss(value, tensordict).squeeze(-1)

        out = {"loss_objective": reduce(-gain), "clip_fraction": clip_fraction,
               "kl_approx": kl_approx.detach().mean()}
        if self.entropy_bonus:
            entropy = self._get_entropy(dist, adv_shape=adv_shape)
            out["entropy"] = entropy.detach().mean()
            out["loss_entropy"] = reduce(self._weighted_loss_entropy(entropy))
        loss_critic, value_clip_fraction, explained_variance = self._fast_loss_critic(tensordict)
        out["loss_critic"] = reduce(loss_critic)
        if value_clip_fraction is not None:
            out["value_clip_fraction"] = value_clip_fraction
        if explained_variance is not None:
            out["explained_variance"] = explained_variance
        out["ESS"] = ess / batch
        ratio = ratio.detach()  # ClipPPOLoss recomputes log_weight.exp() under no_grad: the same values
        out["max_ratio"] = ratio.max()
        out["mean_ratio"] = ratio.mean()
        return TensorDict(out, batch_size=torch.Size([]))
