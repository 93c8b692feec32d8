r"""SD3: twin actors, twin critics and a Boltzmann-softmax value target (Pan et al. 2020).

For each critic ``i ∈ {1, 2}`` the target uses *its own* target actor ``π'_i``:

.. math::

    a_k &= \operatorname{clip}\bigl(\pi'_i(s') + \operatorname{clip}(\epsilon_k, -c, c),\ a_{low}, a_{high}\bigr),
        \quad \epsilon_k \sim \mathcal N(0, \sigma^2 I),\ k = 1..K \\
    Q_{min}(s', a_k) &= \min_{j=1,2} Q'_j(s', a_k) \\
    w_k &= \operatorname{softmax}_k\bigl(\beta\, Q_{min}(s', a_k) - [\text{IS}]\ \log p(\epsilon_k)\bigr) \\
    \operatorname{SoftQ}_i(s') &= \textstyle\sum_k w_k\, Q_{min}(s', a_k) \\
    y_i &= r + \gamma\,(1 - \text{terminated})\ \operatorname{SoftQ}_i(s')

``p`` is the Gaussian density of the *unclipped* noise (importance weights, paper §3.2; off by
default as in the authors' runs). ``β → 0`` gives the mean over the samples, ``β → ∞`` (``inf``
is accepted) their max, and ``K = 1`` TD3's clipped double-Q target with per-critic target actors.
Critic ``i`` regresses ``Q_i(s, a)`` onto ``y_i``; actor ``i`` maximises ``Q_i(s, π_i(s))``.
Truncation is not termination: a truncated ``s'`` is bootstrapped (TorchRL's TD0 estimator reads
``("next", "terminated")``).

The networks follow :class:`~torchrl.objectives.TD3Loss`: both the actors and the critics are
stored as stacked functional parameters (``convert_to_functional(..., expand_dim=2)``, leaves
``[2, ...]``). Pass one module or a list of two:

* actors: one module is twin 0 and a copy re-initialised as TorchRL does is twin 1; a list is
  stacked as given. The parameters and buffers of the module(s) passed then *share storage* with
  their twin's slice of ``actor_network_params``, so an optimiser over ``loss.actor_network_params.values(True, True)``
  trains them and a script that collects with its own actor (as TorchRL's TD3 scripts do) acts
  with the trained weights. (An optimiser over ``actor.parameters()`` trains nothing: the loss's
  gradients go to the stacked parameters.)
* critics: as TD3Loss (one module: two re-initialised copies; a list: stacked as given).

:class:`~fsc_torchrl.objectives.twins.TwinActorPolicy` acts with SD3's rule over both actors.

Networks that are ``TensorDictModule`` s over MLPs (``nn.Linear``, ``nn.LayerNorm``, elementwise
activations, :class:`~fsc_torchrl.modules.ScaledTanh`) are evaluated by
:class:`~fsc_torchrl.objectives.stacked_mlp.StackedMLP` instead of TorchRL's ``vmap`` over the
module (same math, without TensorDict / vmap / parameter swapping, and the target's first critic
layer computed once per state instead of once per sampled action; figures:
docs/design/measurements.md); any other module (e.g. FEDG's guide-bit networks) keeps the ``vmap`` path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import dispatch, TensorDictModule
from tensordict.utils import NestedKey
from torch.distributions import Normal

from torchrl.data.tensor_specs import Bounded, Composite, TensorSpec
from torchrl.objectives.common import LossModule
from torchrl.objectives.utils import (
    _cache_values,
    _vmap_func,
    dispatch_value_estimator,
    distance_loss,
    ValueEstimators,
)

from .action_penalty import diagnostics, penalty, pretanh_from_action
from .behaviour_cloning import DEMONSTRATION_KEY, bc_term, check_weight, demonstration_flags
from .stacked_mlp import cached_leaves, flat_inputs, StackedMLP
from .twins import NUM_TWINS, share_twin_storage

def _action_bounds(
    action_spec: TensorSpec | None, bounds: tuple | None, action_key: NestedKey
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(low, high)`` from a Bounded action spec or explicit bounds (as in TD3Loss)."""
    if (action_spec is None) == (bounds is None):
        raise ValueError(
            "One of 'bounds' and 'action_spec' must be provided, but not both or none. "
            f"Got bounds={bounds} and action_spec={action_spec}."
        )
    if action_spec is not None:
        if isinstance(action_spec, Composite):
            if isinstance(action_key, tuple) and len(action_key) > 1:
                container_shape = action_spec[action_key[:-1]].shape
            else:
                container_shape = action_spec.shape
            action_spec = action_spec[action_key][(0,) * len(container_shape)]
        if not isinstance(action_spec, Bounded):
            raise ValueError(f"action_spec must be Bounded, got {type(action_spec).__name__}")
        low, high = action_spec.space.low, action_spec.space.high
    else:
        low, high = bounds
    low = torch.as_tensor(low, dtype=torch.get_default_dtype())
    high = torch.as_tensor(high, dtype=low.dtype)
    if (low > high).any():
        raise ValueError(f"action low bound {low} is above the high bound {high}")
    return low, high


class SD3Loss(LossModule):
    r"""SD3 loss (Softmax Deep Double Deterministic policy gradients).

    Args:
        actor_network: the deterministic actor (writes ``action``), or a list of two actors.
            The module(s) passed share storage with their twin's parameters (see the module
            docstring), so they act with the trained weights.
        qvalue_network: the critic (reads the observation keys and ``action``, writes
            ``state_action_value``), or a list of two critics.

    Keyword Args:
        action_spec: Bounded action spec (exclusive with ``bounds``).
        bounds: ``(low, high)`` action bounds (exclusive with ``action_spec``).
        num_samples: ``K``, next actions sampled around each target action. Default 50.
        beta: inverse temperature ``β >= 0`` of the Boltzmann softmax (``inf``: hard max).
            Task dependent (it must be compared with the scale of Q); default 10, the
            authors' scripts.
        policy_noise: ``σ`` of the target-action noise. Default 0.2.
        noise_clip: ``c``, the noise is clipped to ``[-c, c]``. Default 0.5.
        importance_sampling: divide the softmax weights by the Gaussian density of the unclipped
            noise (paper §3.2). Default False (the authors' ``imps=0``).
        loss_function: ``"l2"`` (default, the MSE of the paper), ``"l1"`` or ``"smooth_l1"``.
        delay_actor, delay_qvalue: keep target copies of the actors / critics (update them
            with :class:`~torchrl.objectives.SoftUpdate`). Default True.
        separate_losses: as in TD3Loss, parameters shared by actor and critic are only trained
            by the actor loss.
        reduction: ``"mean"`` (default), ``"sum"`` or ``"none"``.
        deactivate_vmap: replace ``vmap`` by a loop (for modules vmap cannot trace).
        use_prioritized_weights: as in TD3Loss.
        fast_path: evaluate MLP networks with :class:`~fsc_torchrl.objectives.stacked_mlp.StackedMLP`
            (default True; other networks always use ``vmap``). The attribute of the same name
            can be switched at any time; :attr:`fast_path_active` tells which path runs.
        pretanh_penalty: ``λ >= 0`` of the pre-tanh action penalty
            (:mod:`~fsc_torchrl.objectives.action_penalty`): each actor's loss gains
            ``λ · mean|Q_i| · mean(max(|u_i| - pretanh_limit, 0)²)``. Default 0 (the plain SD3
            actor loss). ``u`` is the input of the actor's final ``ScaledTanh`` on the lean
            path, else recovered from the action with ``atanh``.
        pretanh_limit: ``|u|`` below which the penalty is zero. Default 0 (quadratic in ``u``).
        bc_weight: ``λ >= 0`` of behaviour cloning on demonstration rows
            (:mod:`~fsc_torchrl.objectives.behaviour_cloning`): each actor's loss gains
            ``λ · mean|Q_i| · d · f_i · mean_a (π_i(s) - a)²`` on rows whose ``demonstration``
            flag ``d`` is set. Default 0 (off; the rows need no flag then).
        bc_q_filter: ``f_i = [Q_i(s, a) > Q_i(s, π_i(s))]``, clone only where the critic rates the
            demonstration higher (default True); False: ``f_i = 1``.

    Calling the loss returns ``loss_actor`` and ``loss_qvalue`` (plus diagnostics) and writes
    the TD error to the ``priority`` key; :meth:`value_loss` and :meth:`actor_loss` can be called
    separately (e.g. for delayed actor updates). The SD3 paper updates both every step.
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable tensordict keys (``loss.set_keys(reward="subgoal_reward")``).

        Attributes:
            action: the action, written by the actor. Defaults to ``"action"``.
            state_action_value: written by the critic. Defaults to ``"state_action_value"``.
            priority: where the TD error is written. Defaults to ``"td_error"``.
            reward: the reward under ``"next"``. Defaults to ``"reward"``.
            done: the done flag under ``"next"``. Defaults to ``"done"``.
            terminated: the termination flag under ``"next"`` (no bootstrap after it).
                Defaults to ``"terminated"``.
            priority_weight: importance weights of a prioritized buffer.
            demonstration: the rows' demonstration flag (read with ``bc_weight > 0``).
                Defaults to ``"demonstration"``.
        """

        action: NestedKey = "action"
        state_action_value: NestedKey = "state_action_value"
        priority: NestedKey = "td_error"
        reward: NestedKey = "reward"
        done: NestedKey = "done"
        terminated: NestedKey = "terminated"
        priority_weight: NestedKey = "priority_weight"
        demonstration: NestedKey = DEMONSTRATION_KEY

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    default_value_estimator = ValueEstimators.TD0
    # only the one-step TD0 form fits: the target is built around V(s'), not along a trajectory
    SUPPORTED_VALUE_ESTIMATORS = (ValueEstimators.TD0,)
    _schedulable_buffers = frozenset({"beta"})
    out_keys = [
        "loss_actor",
        "loss_qvalue",
        "pred_value",
        "state_action_value_actor",
        "next_state_value",
        "target_value",
        "pretanh_abs",
        "saturated_fraction",
    ]

    actor_network: TensorDictModule
    qvalue_network: TensorDictModule
    actor_network_params: TensorDictParams
    qvalue_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    target_qvalue_network_params: TensorDictParams

    def __init__(
        self,
        actor_network: TensorDictModule | list[TensorDictModule],
        qvalue_network: TensorDictModule | list[TensorDictModule],
        *,
        action_spec: TensorSpec | None = None,
        bounds: tuple | None = None,
        num_samples: int = 50,
        beta: float = 10.0,
        policy_noise: float = 0.2,
        noise_clip: float = 0.5,
        importance_sampling: bool = False,
        loss_function: str = "l2",
        delay_actor: bool = True,
        delay_qvalue: bool = True,
        separate_losses: bool = False,
        reduction: str | None = None,
        deactivate_vmap: bool = False,
        use_prioritized_weights: str | bool = "auto",
        fast_path: bool = True,
        pretanh_penalty: float = 0.0,
        pretanh_limit: float = 0.0,
        bc_weight: float = 0.0,
        bc_q_filter: bool = True,
    ) -> None:
        bc_weight = check_weight(bc_weight)
        if not pretanh_penalty >= 0:
            raise ValueError(f"pretanh_penalty must be >= 0, got {pretanh_penalty!r}")
        if not pretanh_limit >= 0:
            raise ValueError(f"pretanh_limit must be >= 0, got {pretanh_limit!r}")
        if int(num_samples) != num_samples or num_samples < 1:
            raise ValueError(f"num_samples must be an integer >= 1, got {num_samples!r}")
        if not beta >= 0:  # also rejects nan
            raise ValueError(f"beta must be >= 0 (inf for a hard max), got {beta!r}")
        if not policy_noise >= 0:
            raise ValueError(f"policy_noise must be >= 0, got {policy_noise!r}")
        if not noise_clip >= 0:
            raise ValueError(f"noise_clip must be >= 0, got {noise_clip!r}")
        if importance_sampling and policy_noise == 0:
            raise ValueError("importance_sampling needs policy_noise > 0 (the density is a Gaussian of std policy_noise)")
        if loss_function not in ("l2", "l1", "smooth_l1"):
            raise ValueError(f"loss_function must be 'l2', 'l1' or 'smooth_l1', got {loss_function!r}")
        for name, net in (("actor_network", actor_network), ("qvalue_network", qvalue_network)):
            if isinstance(net, (list, tuple)) and len(net) != NUM_TWINS:
                raise ValueError(f"{name} must be one module or a list of {NUM_TWINS}, got a list of {len(net)}")
        super().__init__()
        self.use_prioritized_weights = use_prioritized_weights
        self._in_keys = None
        self.delay_actor = delay_actor
        self.delay_qvalue = delay_qvalue
        self.deactivate_vmap = deactivate_vmap
        actors = list(actor_network) if isinstance(actor_network, (list, tuple)) else [actor_network]
        passed = TensorDict.from_module(actors[0]).detach().clone()
        self.convert_to_functional(actor_network, "actor_network", NUM_TWINS, create_target_params=delay_actor)
        if len(actors) == 1:  # TorchRL re-initialised both copies: twin 0 is the module passed
            self._set_twin(0, passed)
        # kept out of the module tree: their parameters are views of actor_network_params
        self.__dict__["_shared_actors"] = actors
        self._share_actor_storage()
        if separate_losses:
            policy_params = list(actors[0].parameters())
        else:
            policy_params = None
        self.convert_to_functional(
            qvalue_network,
            "qvalue_network",
            NUM_TWINS,
            create_target_params=delay_qvalue,
            compare_against=policy_params,
        )
        self.num_samples = int(num_samples)
        self.register_buffer("beta", torch.tensor(float(beta)))
        self.policy_noise = float(policy_noise)
        self.noise_clip = float(noise_clip)
        self.importance_sampling = bool(importance_sampling)
        self.pretanh_penalty = float(pretanh_penalty)
        self.pretanh_limit = float(pretanh_limit)
        self.bc_weight, self.bc_q_filter = bc_weight, bool(bc_q_filter)
        self.loss_function = loss_function
        low, high = _action_bounds(action_spec, bounds, self.tensor_keys.action)
        device = next(iter(self.parameters()), torch.empty(0)).device
        self.register_buffer("min_action", low.to(device))
        self.register_buffer("max_action", high.to(device))
        self.reduction = "mean" if reduction is None else reduction
        self._make_vmap()
        self.fast_path = bool(fast_path)
        self._fast_actor = StackedMLP.from_module(self.actor_network)
        self._fast_critic = StackedMLP.from_module(self.qvalue_network)

    def _set_twin(self, index: int, values: TensorDictBase) -> None:
        """Copy ``values`` into twin ``index`` of the actors (and of their target copies)."""
        stacks = [self.actor_network_params, self._modules.get("target_actor_network_params")]
        with torch.no_grad():
            for stack in (s for s in stacks if s is not None):
                for key, value in values.items(True, True):
                    stack.get(key).data[index].copy_(value)

    def _share_actor_storage(self) -> None:
        for index, module in enumerate(self.__dict__.get("_shared_actors", ())):
            share_twin_storage(module, self.actor_network_params, index)

    def _apply(self, fn):
        out = super()._apply(fn)
        self._share_actor_storage()  # a device / dtype move gave the parameters new storage
        return out

    @property
    def fast_path_active(self) -> bool:
        """Whether the losses run the :class:`StackedMLP` path (``fast_path`` is set, both
        networks are understood, the critic reads the action and the actor writes it)."""
        actor, critic = self._fast_actor, self._fast_critic
        return (self.fast_path and actor is not None and critic is not None
                and actor.out_keys == [self.tensor_keys.action] and self.tensor_keys.action in critic.in_keys)

    # -- pickling (a multi-process collector sends the acting policy, and with it the loss) ---
    def __getstate__(self) -> dict:
        # vmap closures do not pickle; caches would keep pointing at the original's tensors
        return {k: v for k, v in super().__getstate__().items()
                if not k.startswith("_cache") and k not in ("_vmap_qvalue_network00", "_vmap_actor_network00")}

    def __setstate__(self, state: dict) -> None:
        super().__setstate__(state)
        self._make_vmap()
        self._share_actor_storage()

    def _make_vmap(self) -> None:
        self._vmap_qvalue_network00 = _vmap_func(
            self.qvalue_network, randomness=self.vmap_randomness, pseudo_vmap=self.deactivate_vmap
        )
        self._vmap_actor_network00 = _vmap_func(
            self.actor_network, randomness=self.vmap_randomness, pseudo_vmap=self.deactivate_vmap
        )

    # -- keys -------------------------------------------------------------------------------
    def _forward_value_estimator_keys(self, **kwargs) -> None:
        if self._value_estimator is not None:
            self._value_estimator.set_keys(
                value=self.tensor_keys.state_action_value,
                reward=self.tensor_keys.reward,
                done=self.tensor_keys.done,
                terminated=self.tensor_keys.terminated,
            )
        self._set_in_keys()

    @property
    def _state_keys(self) -> list[NestedKey]:
        """Inputs of the actor and of the critic except the action (what a state needs)."""
        keys = [*self.actor_network.in_keys, *self.qvalue_network.in_keys]
        return [k for k in dict.fromkeys(keys) if k != self.tensor_keys.action]

    def _set_in_keys(self) -> None:
        keys = [
            self.tensor_keys.action,
            ("next", self.tensor_keys.reward),
            ("next", self.tensor_keys.done),
            ("next", self.tensor_keys.terminated),
            *self._state_keys,
            *[("next", key) for key in self._state_keys],
        ]
        self._in_keys = list(dict.fromkeys(keys))

    @property
    def in_keys(self):
        if self._in_keys is None:
            self._set_in_keys()
        return self._in_keys

    @in_keys.setter
    def in_keys(self, values):
        self._in_keys = values

    # -- network calls ----------------------------------------------------------------------
    @property
    @_cache_values
    def _cached_detach_qvalue_network_params(self):
        return self.qvalue_network_params.detach()

    def _twin_actions(self, states: TensorDictBase, params: TensorDictBase) -> torch.Tensor:
        """``[2, *batch, A]``: actor i's action at each state, with stacked params ``params``."""
        td = states.select(*self.actor_network.in_keys, strict=False).expand(NUM_TWINS, *states.batch_size)
        return self._vmap_actor_network00(td, params).get(self.tensor_keys.action)

    def _twin_q(self, states: TensorDictBase, actions: torch.Tensor, params: TensorDictBase) -> torch.Tensor:
        """``[2, *batch]``: critic i at ``(s, actions[i])``; ``states`` has batch ``[2, *batch]``."""
        td = states.select(*self.qvalue_network.in_keys, strict=False).clone(False)
        td.set(self.tensor_keys.action, actions)
        return self._vmap_qvalue_network00(td, params).get(self.tensor_keys.state_action_value).squeeze(-1)

    def _draw_target_noise(self, shape: torch.Size, like: torch.Tensor) -> torch.Tensor:
        """Unclipped target-action noise ``σ·N(0, I)`` of shape ``[2, K, *batch, A]``."""
        return torch.randn(shape, dtype=like.dtype, device=like.device) * self.policy_noise

    def soft_state_value(self, states: TensorDictBase) -> torch.Tensor:
        r"""``[2, *batch]``: :math:`\operatorname{SoftQ}_i(s)` for each twin ``i`` (no gradient).

        ``states`` holds the state entries (batch ``[*batch]``), e.g. ``tensordict["next"]``.
        """
        return self._level_soft_values([states])[:, 0]

    def _level_soft_values(self, levels: list[TensorDictBase]) -> torch.Tensor:
        """``[2, L, *batch]``: ``SoftQ_i`` at the states of each of the ``L`` blocks (same batch).

        The target noise is drawn once for all ``L * numel`` states (level-major)."""
        batch = levels[0].batch_size
        if self.fast_path_active:
            values = self._fast_soft_values(levels)
        else:
            states = torch.stack([lvl.select(*self._state_keys, strict=False) for lvl in levels], 0)
            values = self._vmap_soft_values(states.reshape(-1))
        return values.reshape(NUM_TWINS, len(levels), *batch)

    def _target_samples(self, target_actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(samples, noise)``, each ``[2 (actor i), K, M, A]``, around ``target_actions`` ``[2, M, A]``."""
        noise = self._draw_target_noise(
            torch.Size([NUM_TWINS, self.num_samples, *target_actions.shape[1:]]), target_actions
        )
        sampled = (target_actions.unsqueeze(1) + noise.clamp(-self.noise_clip, self.noise_clip)).clamp(
            self.min_action, self.max_action
        )
        return sampled, noise

    def _vmap_soft_values(self, flat: TensorDictBase) -> torch.Tensor:
        """``[2, M]``: SoftQ at the states of ``flat`` (batch ``[M]``), by TorchRL's vmap."""
        num = flat.shape[0]
        with torch.no_grad():
            target_actions = self._twin_actions(flat, self.target_actor_network_params)  # [2, M, A]
            sampled, noise = self._target_samples(target_actions)
            # every target critic j scores every actor's samples; the clipped double-Q is min_j
            per_actor = flat.expand(NUM_TWINS, self.num_samples, num)
            per_critic = per_actor.select(*self.qvalue_network.in_keys, strict=False).expand(
                NUM_TWINS, NUM_TWINS, self.num_samples, num
            )
            q = self._twin_q(
                per_critic,
                sampled.expand(NUM_TWINS, *sampled.shape),
                self.target_qvalue_network_params,
            )  # [2 (critic j), 2 (actor i), K, M]
            return self._boltzmann_softmax(q.min(0).values, noise)

    # -- the StackedMLP path (same math as the vmap path above) ------------------------------
    def _fast_soft_values(self, levels: list[TensorDictBase]) -> torch.Tensor:
        """``[2, M]``: SoftQ at the states of the blocks, with :class:`StackedMLP`."""
        actor, critic = self._fast_actor, self._fast_critic
        action_index = critic.in_keys.index(self.tensor_keys.action)
        with torch.no_grad():
            target_actions = actor(cached_leaves(self, actor, "target_actor_network_params"), flat_inputs(levels, actor.in_keys))
            sampled, noise = self._target_samples(target_actions)  # [2 (actor i), K, M, A]
            state_keys = [key for key in critic.in_keys if key != self.tensor_keys.action]
            inputs = flat_inputs(levels, state_keys)
            inputs.insert(action_index, None)
            num = sampled.shape[2]
            q = critic.sampled(cached_leaves(self, critic, "target_qvalue_network_params"), inputs, action_index,
                               sampled.reshape(NUM_TWINS * self.num_samples, num, -1))  # [2 (critic j), 2K, M, 1]
            q_min = q.view(NUM_TWINS, NUM_TWINS, self.num_samples, num).min(0).values
            return self._boltzmann_softmax(q_min, noise)

    def _current_q(self, tensordict: TensorDictBase) -> torch.Tensor:
        """``[2, *batch]``: critic i at the rows' ``(s, a)``."""
        batch = tensordict.batch_size
        if self.fast_path_active:
            critic = self._fast_critic
            q = critic(cached_leaves(self, critic, "qvalue_network_params"), flat_inputs(tensordict, critic.in_keys))
            return q.view(NUM_TWINS, *batch)
        states = tensordict.select(*self._state_keys, strict=False).expand(NUM_TWINS, *batch)
        action = tensordict.get(self.tensor_keys.action)
        return self._twin_q(states, action.expand(NUM_TWINS, *action.shape), self.qvalue_network_params)

    def _actions_and_own_q(self, tensordict: TensorDictBase, detach_critic: bool,
                           pretanh: bool = False) -> tuple[torch.Tensor, ...]:
        """``([2, *batch, A], [2, *batch])``: actor i's action at the rows' states and critic i's
        value of it (current parameters; the critic's detached if ``detach_critic``); with
        ``pretanh`` also the actors' pre-tanh outputs ``u`` ``[2, *batch, A]``."""
        batch = tensordict.batch_size
        pre = None
        if self.fast_path_active:
            actor, critic = self._fast_actor, self._fast_critic
            leaves, obs = cached_leaves(self, actor, "actor_network_params"), flat_inputs(tensordict, actor.in_keys)
            if pretanh and actor.squashes:
                actions, pre = actor.with_pre_squash(leaves, obs)
            else:
                actions = actor(leaves, obs)
            states = flat_inputs(tensordict, [key for key in critic.in_keys if key != self.tensor_keys.action])
            inputs = [actions if key == self.tensor_keys.action else states.pop(0).expand(NUM_TWINS, *actions.shape[1:-1], -1)
                      for key in critic.in_keys]
            q = critic(cached_leaves(self, critic, "qvalue_network_params", detach=detach_critic), inputs)
            actions, q = actions.view(NUM_TWINS, *batch, -1), q.view(NUM_TWINS, *batch)
            pre = None if pre is None else pre.view(NUM_TWINS, *batch, -1)
        else:
            critic_params = self._cached_detach_qvalue_network_params if detach_critic else self.qvalue_network_params
            actions = self._twin_actions(tensordict, self.actor_network_params)
            states = tensordict.select(*self._state_keys, strict=False).expand(NUM_TWINS, *batch)
            q = self._twin_q(states, actions, critic_params)
        if not pretanh:
            return actions, q
        if pre is None:
            pre = pretanh_from_action(actions, self.min_action, self.max_action)
        return actions, q, pre

    def _boltzmann_softmax(self, q: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """Softmax-weighted mean over the sample dim (1) of ``q`` ``[2, K, M]``."""
        if math.isinf(self.beta.item()):
            return q.max(1).values
        logits = self.beta * q
        if self.importance_sampling:
            # E[exp(βQ)Q/p] / E[exp(βQ)/p]: dividing by p is subtracting log p from the logits
            log_density = Normal(0.0, self.policy_noise).log_prob(noise).sum(-1)
            logits = logits - log_density
        weights = torch.softmax(logits, dim=1)
        return (weights * q).sum(1)

    def _bootstrap(self, transition: TensorDictBase, next_value: torch.Tensor) -> torch.Tensor:
        """``r + γ(1 - terminated)·next_value`` by TorchRL's value estimator (``[*batch]``)."""
        return self.value_estimator.value_estimate(transition, next_value=next_value.unsqueeze(-1)).squeeze(-1)

    def target_value(self, tensordict: TensorDictBase) -> torch.Tensor:
        """``[2, *batch]``: the regression target ``y_i`` of each critic (no gradient)."""
        return self._target_and_next_value(tensordict)[0]

    def _target_and_next_value(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """``(y, SoftQ(s'))``, each ``[2, *batch]``."""
        next_value = self.soft_state_value(tensordict.get("next"))
        target = torch.stack([self._bootstrap(tensordict, v) for v in next_value.unbind(0)])
        return target, next_value

    # -- losses -----------------------------------------------------------------------------
    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """``-Σ_i Q_i(s, π_i(s))``: each actor ascends its own critic (critics are detached);
        plus the pre-tanh penalty (``pretanh_penalty > 0``) and behaviour cloning on demonstration
        rows (``bc_weight > 0``), see the class docstring."""
        weights = self._maybe_get_priority_weight(tensordict)
        actions, q, pre = self._actions_and_own_q(tensordict, detach_critic=True, pretanh=True)
        per_sample = -q
        if self.pretanh_penalty > 0:
            per_sample = per_sample + torch.stack([penalty(q_i, u_i, self.pretanh_penalty, self.pretanh_limit)
                                                   for q_i, u_i in zip(q.unbind(0), pre.unbind(0))])
        extra = {}
        if self.bc_weight > 0:
            demonstration = demonstration_flags(tensordict, self.tensor_keys.demonstration)
            with torch.no_grad():
                q_demo = self._current_q(tensordict) if self.bc_q_filter else (None,) * NUM_TWINS
            terms = [bc_term(q_i, a_i, tensordict.get(self.tensor_keys.action), demonstration, self.bc_weight, qd_i)
                     for q_i, a_i, qd_i in zip(q.unbind(0), actions.unbind(0), q_demo)]
            per_sample = per_sample + torch.stack([term for term, _ in terms])
            extra = {key: torch.stack([d[key] for _, d in terms]).mean() for key in terms[0][1]}
        loss_actor = self._reduce_loss(per_sample.sum(0), tensordict=tensordict, weights=weights)
        return loss_actor, {"state_action_value_actor": q.detach(), **diagnostics(pre), **extra}

    def value_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """``Σ_i ‖Q_i(s, a) - y_i‖``: critic i regresses onto the target of its own actor."""
        weights = self._maybe_get_priority_weight(tensordict)
        tensordict = tensordict.clone(False)
        target, next_value = self._target_and_next_value(tensordict)
        current = self._current_q(tensordict)
        loss_qval = distance_loss(current, target, loss_function=self.loss_function).sum(0)
        metadata = {
            "td_error": (current - target).pow(2).detach(),
            "pred_value": current.detach(),
            "target_value": target.detach(),
            "next_state_value": next_value.detach(),
        }
        loss_qval = self._reduce_loss(loss_qval, tensordict=tensordict, weights=weights)
        return loss_qval, metadata

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        loss_actor, metadata_actor = self.actor_loss(tensordict)
        loss_qval, metadata_value = self.value_loss(tensordict)
        tensordict.set(self.tensor_keys.priority, metadata_value.pop("td_error").max(0).values)
        return TensorDict(loss_actor=loss_actor, loss_qvalue=loss_qval, **metadata_actor, **metadata_value)

    def make_value_estimator(self, value_type: ValueEstimators = None, **hyperparams):
        value_type, hp = self._prepare_value_estimator_kwargs(value_type, **hyperparams)
        if value_type is None:
            return self
        # the bootstrap value is passed explicitly (next_value=SoftQ), so no value network
        dispatch_value_estimator(
            self,
            value_type,
            supported=self.SUPPORTED_VALUE_ESTIMATORS,
            tensor_keys={
                "value": self.tensor_keys.state_action_value,
                "reward": self.tensor_keys.reward,
                "done": self.tensor_keys.done,
                "terminated": self.tensor_keys.terminated,
            },
            value_network=None,
            **hp,
        )
        return self
