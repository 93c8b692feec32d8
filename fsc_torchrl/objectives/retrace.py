"""SAC with Retrace(λ) critic targets (Munos et al. 2016, "Safe and efficient off-policy
reinforcement learning").

TorchRL 0.14 has no Retrace for Q-functions: its value estimators
(``torchrl.objectives.value``: ``TD0Estimator``, ``TD1Estimator``, ``TDLambdaEstimator``,
``GAE``, ``MultiAgentGAE``, ``VTrace``) contain no Retrace operator (``grep -ri retrace`` over
the installed ``torchrl`` package finds nothing). Its nearest relative is ``VTrace`` (IMPALA),
which uses the same truncated importance weights but builds *state-value* targets v_s for a
V-network, not state-action targets for a critic Q(s, a). Hence :func:`retrace_targets` here,
and :class:`SACRetraceLoss`, TorchRL's :class:`~torchrl.objectives.SACLoss` whose critic
regresses to it over replayed sequences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import set_composite_lp_aggregate
from tensordict.utils import NestedKey
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import SACLoss
from torchrl.objectives.sac import compute_rsample_log_prob

__all__ = ["SACRetraceLoss", "retrace_targets"]


def retrace_targets(q_taken: torch.Tensor, v_next: torch.Tensor, rewards: torch.Tensor, log_pi: torch.Tensor,
                    log_mu: torch.Tensor, done: torch.Tensor, terminated: torch.Tensor, gamma: float | torch.Tensor,
                    lmbda: float, truncation: float = 1.0) -> torch.Tensor:
    r"""Retrace(λ) targets of the state-action values along sequences of transitions.

    Every argument is ``[B, T]`` (time last; more leading batch dims work too), and index ``t``
    describes transition ``t``, ``(s_t, a_t, r_t, s_{t+1})``, of a sequence of consecutive
    replay rows::

        q_taken[b, t]     Q(s_t, a_t), the (target) critic at the stored action
        v_next[b, t]      V(s_{t+1}) = E_{a~π}[Q(s_{t+1}, a) - α log π(a|s_{t+1})]
        rewards[b, t]     r_t
        log_pi[b, t]      log π(a_t|s_t), current policy, stored action
        log_mu[b, t]      log μ(a_t|s_t), behaviour policy (the one that acted)
        done[b, t]        transition t ends its episode (terminated or truncated)
        terminated[b, t]  s_{t+1} is terminal (no bootstrap)

    With ``c_t = λ min(truncation, π(a_t|s_t) / μ(a_t|s_t))`` the targets follow the backward
    recursion

    .. math::

        G_t = r_t + γ (1 - \mathrm{terminated}_t) V(s_{t+1})
              + γ (1 - \mathrm{done}_t) c_{t+1} (G_{t+1} - Q(s_{t+1}, a_{t+1})),

    cut at the sequence end (``G_{T-1}`` is the one-step target) and after every done step, so
    a row that starts a new episode inside the sequence never corrects an earlier one. A
    truncated step (done, not terminated) still bootstraps from ``V(s_{t+1})``. ``q_taken[..., 0]``
    and the weight ``c_0`` are not used (the correction only reaches back from ``t + 1``).

    Parameters
    ----------
    q_taken, v_next, rewards, log_pi, log_mu : Tensor
        Float tensors of one shape ``[B, T]``.
    done, terminated : Tensor
        Bool or 0/1 tensors of the same shape.
    gamma : float or Tensor
        Discount factor.
    lmbda : float
        Trace decay λ ≥ 0 (0: one-step TD targets).
    truncation : float, default 1.0
        Upper bound of the importance ratio (Retrace's 1; ``math.inf``: no truncation).

    Returns
    -------
    Tensor
        The targets ``G``, shape ``[B, T]``; computed without building a graph only when the
        inputs carry none (call it under ``torch.no_grad()`` for critic targets).
    """
    shape = q_taken.shape
    named = dict(v_next=v_next, rewards=rewards, log_pi=log_pi, log_mu=log_mu, done=done, terminated=terminated)
    for name, x in named.items():
        if x.shape != shape:
            raise ValueError(f"retrace_targets: {name} has shape {tuple(x.shape)}, q_taken {tuple(shape)}; "
                             "all inputs must be [B, T] alike")
    if q_taken.ndim < 1 or shape[-1] < 1:
        raise ValueError(f"retrace_targets needs a time dimension of at least one step, got shape {tuple(shape)}")
    if not lmbda >= 0:
        raise ValueError(f"retrace_targets: lmbda must be >= 0, got {lmbda}")
    if not truncation > 0:
        raise ValueError(f"retrace_targets: truncation must be > 0, got {truncation}")
    dtype = q_taken.dtype
    not_done = 1.0 - done.to(dtype)
    # clamp the log-ratio before exp: min(trunc, exp(x)) == exp(min(log trunc, x)) without
    # overflowing to inf when μ gave the stored action a tiny probability
    c = lmbda * torch.exp(torch.clamp(log_pi - log_mu, max=math.log(truncation)))
    one_step = rewards + gamma * (1.0 - terminated.to(dtype)) * v_next
    g = one_step[..., -1]
    targets = [g]
    for t in range(shape[-1] - 2, -1, -1):
        g = one_step[..., t] + gamma * not_done[..., t] * c[..., t + 1] * (g - q_taken[..., t + 1])
        targets.append(g)
    return torch.stack(targets[::-1], dim=-1)


class SACRetraceLoss(SACLoss):
    """:class:`torchrl.objectives.SACLoss` (v2, twin Q-values) whose critics regress to
    Retrace(λ) targets over replayed sequences instead of one-step TD targets.

    Same constructor, keys, twin critics, alpha handling, actor and alpha losses as SACLoss;
    only the critic target differs. The input is a TensorDict of sequences ``[B, T]`` of
    consecutive replay rows (the rows may cross episode boundaries: ``("next", "done")`` cuts the
    trace) with root keys ``observation`` (the actor's and critic's in-keys), ``action``, the
    behaviour policy's log-probability of the stored action (``tensor_keys.behaviour_log_prob``,
    default ``"behaviour_log_prob"``, ``[B, T]`` or ``[B, T, 1]``) and ``("next", ...)`` with
    ``reward``, ``done``, ``terminated`` and the observation.

    The target (:func:`retrace_targets`, under ``no_grad``) uses the target critics:
    ``Q(s_t, a_t)`` and ``V(s_{t+1}) = Q(s_{t+1}, a') - α log π(a'|s_{t+1})`` with one draw
    ``a' ~ π``, each the minimum over the twins as SACLoss takes it, and ``log π(a_t|s_t)``
    from the current actor. Every twin's ``Q(s_t, a_t)`` at every step regresses to it with the
    configured ``loss_function`` (summed over twins, reduced over ``[B, T]`` as SACLoss does).
    The actor and alpha losses are SACLoss's over the ``B * T`` states of the batch flattened.
    γ is the value estimator's (``loss.make_value_estimator(gamma=...)``, as for SACLoss); the
    estimator itself is not evaluated.

    Parameters
    ----------
    actor_network, qvalue_network : TensorDictModule
        As :class:`~torchrl.objectives.SACLoss` (no state-value network: SAC v2 only).
    lmbda : float, default 1.0
        Retrace's trace decay λ.
    truncation : float, default 1.0
        Upper bound of the importance ratio π/μ in the trace (Retrace: 1).
    **kwargs
        As :class:`~torchrl.objectives.SACLoss` (``skip_done_states`` is not supported).
    """

    @dataclass
    class _AcceptedKeys(SACLoss._AcceptedKeys):
        """SACLoss's keys plus ``behaviour_log_prob``: log μ(a_t|s_t) of the stored action."""

        behaviour_log_prob: NestedKey = "behaviour_log_prob"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys

    def __init__(self, actor_network, qvalue_network, value_network=None, *, lmbda: float = 1.0,
                 truncation: float = 1.0, **kwargs) -> None:
        if value_network is not None:
            raise ValueError("SACRetraceLoss is SAC v2: the Retrace target replaces the state-value network, "
                             "pass value_network=None")
        if kwargs.get("skip_done_states", False):
            raise ValueError("SACRetraceLoss does not support skip_done_states: the trace needs V(s') at every step")
        if not lmbda >= 0:
            raise ValueError(f"lmbda must be >= 0, got {lmbda}")
        if not truncation > 0:
            raise ValueError(f"truncation must be > 0, got {truncation}")
        super().__init__(actor_network, qvalue_network, None, **kwargs)
        self.lmbda = float(lmbda)
        self.truncation = float(truncation)

    def _set_in_keys(self):
        super()._set_in_keys()
        self._in_keys = sorted(set(self._in_keys) | {self.tensor_keys.behaviour_log_prob}, key=str)

    def _check_sequences(self, tensordict: TensorDictBase) -> None:
        key = self.tensor_keys.behaviour_log_prob
        if tensordict.get(key, None) is None:
            raise ValueError(f"missing key {key!r}: Retrace needs the behaviour policy's log-probabilities of the "
                             "stored actions in the replay rows (record them at collection, e.g. the collector "
                             "policy's log-prob, or set_keys(behaviour_log_prob=...))")
        if tensordict.batch_dims != 2:
            raise ValueError(f"SACRetraceLoss expects a TensorDict of sequences [B, T], got batch size "
                             f"{tuple(tensordict.batch_size)}")

    def _per_step(self, tensordict: TensorDictBase, key: NestedKey) -> torch.Tensor:
        """The entry ``key`` as ``[B, T]`` (drops a trailing singleton feature dim)."""
        return tensordict.get(key).reshape(tensordict.batch_size)

    def _min_target_q(self, tensordict: TensorDictBase) -> torch.Tensor:
        """``[2 (twin), B, T]`` -> ``[B, T]``: the smaller target critic at the rows' action."""
        td = self._vmap_qnetworkN0(tensordict.select(*self.qvalue_network.in_keys, strict=False),
                                   self.target_qvalue_network_params)
        return td.get(self.tensor_keys.state_action_value).squeeze(-1).min(0)[0]

    def _compute_target_v2(self, tensordict: TensorDictBase) -> torch.Tensor:
        """Retrace(λ) targets ``[B, T]`` of the sequences (see the class docstring)."""
        self._check_sequences(tensordict)
        keys = self.tensor_keys
        with torch.no_grad():
            with set_exploration_type(ExplorationType.RANDOM), set_composite_lp_aggregate(True), \
                    self.actor_network_params.to_module(self.actor_network, preserve_module_state=False):
                next_td = tensordict.get("next").select(*self.actor_network.in_keys, *self.qvalue_network.in_keys,
                                                        strict=False)
                next_action, next_log_prob = compute_rsample_log_prob(self.actor_network.get_dist(next_td))
                next_td.set(keys.action, next_action)
                # π of the stored action, to weigh the trace; a select so that the actor's
                # loc / scale do not land in the caller's rows
                states = tensordict.select(*self.actor_network.in_keys, strict=False)
                log_pi = self.actor_network.get_dist(states).log_prob(tensordict.get(keys.action))
            alpha = self._alpha
            v_next = self._min_target_q(next_td) - alpha * next_log_prob.reshape(tensordict.batch_size)
            q_taken = self._min_target_q(tensordict)
            return retrace_targets(
                q_taken, v_next, self._per_step(tensordict, ("next", keys.reward)),
                log_pi.reshape(tensordict.batch_size), self._per_step(tensordict, keys.behaviour_log_prob),
                self._per_step(tensordict, ("next", keys.done)), self._per_step(tensordict, ("next", keys.terminated)),
                self.value_estimator.gamma, self.lmbda, self.truncation)

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """SACLoss's actor loss over the ``B * T`` states flattened (its ``log_prob`` comes back
        ``[B, T]``, as does the loss with ``reduction="none"``)."""
        loss, metadata = super().actor_loss(tensordict.reshape(-1))
        shape = tensordict.batch_size
        if loss.ndim == 1 and loss.numel() == shape.numel():
            loss = loss.view(shape)
        return loss, {"log_prob": metadata["log_prob"].view(shape)}
