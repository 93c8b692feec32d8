"""Each algorithm's update written in plain PyTorch (``nn.Sequential`` twins, ``torch.optim.Adam``,
no TensorDict), from the weights of an :class:`~fsc_torchrl.training.algorithms.Algorithm`.

They are the yardstick of ``recipes/benchmark.py update=<algo>`` (how much the TorchRL losses
cost over the bare math) and the tests' proof that our updates compute that math: started from
the same weights and given the same random draws (the same ``torch.randn`` calls in the same
order), a reference and :meth:`Algorithm.update` end with the same parameters.

The references are written as a PyTorch user would write them: one network per twin, the
critic on ``cat([observation, action])``, every sampled target action run through the whole
critic, one ``Adam`` per role, a ``lerp_`` loop for the soft target update.

>>> reference = make_reference_update(algorithm)     # copies its current weights
>>> batch = reference.batch_from_rows(rows)          # plain tensors, once per batch
>>> reference.update(batch)
"""

from __future__ import annotations

import abc
import copy
import math
from typing import Dict, List

import torch
from tensordict import TensorDictBase
from torch import nn

from ..data.multistep import next_level_key, TRANSITION_VALID_KEY
from .algorithms import Algorithm, DeterministicActorCritic, ProximalPolicyOptimization, SoftActorCritic

Batch = Dict[str, object]


def plain_network(module, params: TensorDictBase) -> nn.Sequential:
    """An ``nn.Sequential`` of the leaf layers of TorchRL module ``module`` (a
    ``TensorDictModule`` over nested ``nn.Sequential`` / ``MLP``), holding a copy of ``params``
    (unstacked, keys as ``TensorDict.from_module(module)``)."""
    inner = copy.deepcopy(module.module)
    state = {".".join(key[1:]): value.detach().clone() for key, value in params.items(True, True)}
    inner.load_state_dict(state)
    layers: List[nn.Module] = []

    def flatten(sub: nn.Module) -> None:
        if isinstance(sub, nn.Sequential):
            for child in sub.children():
                flatten(child)
        else:
            layers.append(sub)

    flatten(inner)
    return nn.Sequential(*layers)


def _soft_update(targets: List[nn.Module], sources: List[nn.Module], tau: float) -> None:
    with torch.no_grad():
        for target, source in zip(targets, sources):
            for t, s in zip(target.parameters(), source.parameters()):
                t.lerp_(s, tau)


def _adam_step(optimizer: torch.optim.Optimizer, loss: torch.Tensor) -> None:
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()


class ReferenceUpdate(abc.ABC):
    """The plain-PyTorch update of one algorithm (see the module docstring)."""

    @abc.abstractmethod
    def batch_from_rows(self, rows: TensorDictBase) -> Batch:
        """The plain tensors of replay rows ``rows`` (batch ``[B]``) that :meth:`update` reads."""

    @abc.abstractmethod
    def update(self, batch: Batch) -> None:
        """One gradient update, as :meth:`Algorithm.update` does it."""

    @abc.abstractmethod
    def parameters_by_name(self) -> Dict[str, torch.Tensor]:
        """Every trained and target parameter, named and shaped as in the algorithm's loss
        (``"actor_network_params.module.0.0.weight"`` etc., twins stacked)."""


def _stacked(prefix: str, nets: List[nn.Sequential], names: List[str]) -> Dict[str, torch.Tensor]:
    """``{prefix.name: stack over nets}`` for the parameters of ``nets`` in the order of ``names``."""
    params = [list(net.parameters()) for net in nets]
    return {f"{prefix}.{name}": torch.stack([p[i].detach() for p in params]) for i, name in enumerate(names)}


def _param_names(params: TensorDictBase) -> List[str]:
    return [".".join(key) for key, value in params.items(True, True) if isinstance(value, nn.Parameter)]


class DeterministicReference(ReferenceUpdate):
    """TD3 (``num_actors=1``, TorchRL's TD3Loss math) and the SD3 family (twin actors, K sampled
    target actions, Boltzmann softmax, the max / n-step operator over ``num_steps`` levels)."""

    def __init__(self, algorithm: DeterministicActorCritic) -> None:
        loss = algorithm.loss
        self.td3 = algorithm.name == "td3"
        self.num_steps = algorithm.num_steps
        self.policy_delay = algorithm.policy_delay
        self.num_updates = algorithm.num_updates
        self.gamma = float(loss.value_estimator.gamma)
        self.tau = 1.0 - float(algorithm.target_updater.eps)
        self.policy_noise, self.noise_clip = float(loss.policy_noise), float(loss.noise_clip)
        self.low, self.high = loss.min_action.clone(), loss.max_action.clone()
        self.num_samples = 1 if self.td3 else loss.num_samples
        self.beta = None if self.td3 else float(loss.beta)
        self.operator = getattr(loss, "operator", "max")
        self.pretanh_penalty = float(getattr(loss, "pretanh_penalty", 0.0))
        self.pretanh_limit = float(getattr(loss, "pretanh_limit", 0.0))
        if not self.td3 and loss.importance_sampling:
            raise ValueError("the reference has no importance sampling")
        if algorithm.max_grad_norm is not None or loss.loss_function != "l2":
            raise ValueError("the reference implements max_grad_norm=None and loss_function='l2' only")
        self.state_key = [k for k in loss.qvalue_network.in_keys if k != loss.tensor_keys.action]
        if self.state_key != list(loss.actor_network.in_keys) or len(self.state_key) != 1:
            raise ValueError("the reference needs actor and critic reading one state entry")
        self.state_key = self.state_key[0]
        actors = [loss.actor_network_params] if self.td3 else list(loss.actor_network_params.unbind(0))
        target_actors = [loss.target_actor_network_params] if self.td3 else list(
            loss.target_actor_network_params.unbind(0))
        self.actors = [plain_network(loss.actor_network, p) for p in actors]
        self.target_actors = [plain_network(loss.actor_network, p) for p in target_actors]
        self.critics = [plain_network(loss.qvalue_network, p) for p in loss.qvalue_network_params.unbind(0)]
        self.target_critics = [plain_network(loss.qvalue_network, p) for p in loss.target_qvalue_network_params.unbind(0)]
        for net in self.target_actors + self.target_critics:
            net.requires_grad_(False)
        actor_opt, critic_opt = algorithm.optimizers["actor"], algorithm.optimizers["critic"]
        self.actor_opt = torch.optim.Adam([p for a in self.actors for p in a.parameters()],
                                          lr=actor_opt.param_groups[0]["lr"])
        self.critic_opt = torch.optim.Adam([p for c in self.critics for p in c.parameters()],
                                           lr=critic_opt.param_groups[0]["lr"])
        self._actor_names = _param_names(loss.actor_network_params)
        self._critic_names = _param_names(loss.qvalue_network_params)

    def batch_from_rows(self, rows: TensorDictBase) -> Batch:
        flat = lambda x: x.reshape(x.shape[0], -1)  # noqa: E731
        levels = []
        for k in range(1, max(self.num_steps, 1) + 1):
            level = rows.get(next_level_key(k))
            levels.append({
                "state": flat(level.get(self.state_key)),
                "reward": level.get("reward").reshape(-1),
                "terminated": level.get("terminated").reshape(-1),
                "done": level.get("done").reshape(-1),
                "valid": level.get(TRANSITION_VALID_KEY).reshape(-1) if k > 1 else None,
            })
        return {"state": flat(rows.get(self.state_key)), "action": flat(rows.get("action")), "levels": levels}

    # -- targets ------------------------------------------------------------------------------
    def _soft_values(self, states: torch.Tensor) -> List[torch.Tensor]:
        """``[M]`` per twin i: SoftQ_i at ``states`` ``[M, D]``."""
        num = states.shape[0]
        action_dim = self.low.shape[-1]
        noise = torch.randn(2, self.num_samples, num, action_dim) * self.policy_noise
        values = []
        for i in range(2):
            action = self.target_actors[i](states)
            sampled = (action + noise[i].clamp(-self.noise_clip, self.noise_clip)).clamp(self.low, self.high)
            x = torch.cat([states.expand(self.num_samples, *states.shape), sampled], -1)
            q = torch.minimum(self.target_critics[0](x), self.target_critics[1](x)).squeeze(-1)  # [K, M]
            if math.isinf(self.beta):
                values.append(q.max(0).values)
            else:
                values.append((torch.softmax(self.beta * q, 0) * q).sum(0))
        return values

    def _sd3_targets(self, batch: Batch) -> List[torch.Tensor]:
        levels = batch["levels"]
        size = batch["state"].shape[0]
        n = len(levels)
        values = [v.split(size) for v in self._soft_values(torch.cat([lvl["state"] for lvl in levels]))]
        targets = []
        for i in range(2):
            tail = values[i][n - 1]
            for k in range(n - 1, 0, -1):
                here = values[i][k - 1]
                nxt = levels[k]
                extended = nxt["reward"] + self.gamma * (~nxt["terminated"]).float() * tail
                if self.operator == "max":
                    extended = torch.maximum(here, extended)
                tail = torch.where(nxt["valid"] & ~levels[k - 1]["done"], extended, here)
            first = levels[0]
            targets.append(first["reward"] + self.gamma * (~first["terminated"]).float() * tail)
        return targets

    def _td3_target(self, batch: Batch) -> torch.Tensor:
        noise = (torch.randn_like(batch["action"]) * self.policy_noise).clamp(-self.noise_clip, self.noise_clip)
        level = batch["levels"][0]
        with torch.no_grad():
            action = (self.target_actors[0](level["state"]) + noise).clamp(self.low, self.high)
            x = torch.cat([level["state"], action], -1)
            q = torch.minimum(self.target_critics[0](x), self.target_critics[1](x)).squeeze(-1)
        return level["reward"] + self.gamma * (~level["terminated"]).float() * q

    # -- update -------------------------------------------------------------------------------
    def update(self, batch: Batch) -> None:
        if self.td3:
            target = self._td3_target(batch)
            targets = [target, target]
        else:
            with torch.no_grad():
                targets = self._sd3_targets(batch)
        x = torch.cat([batch["state"], batch["action"]], -1)
        critic_loss = sum(((critic(x).squeeze(-1) - y) ** 2) for critic, y in zip(self.critics, targets)).mean()
        _adam_step(self.critic_opt, critic_loss)
        if self.num_updates % self.policy_delay == 0:
            state = batch["state"]
            for critic in self.critics:
                critic.requires_grad_(False)
            actor_loss = 0.0
            for actor, critic in zip(self.actors, self.critics):
                u = actor[:-1](state)  # before the final ScaledTanh
                q = critic(torch.cat([state, actor[-1](u)], -1)).squeeze(-1)
                actor_loss = actor_loss - q.mean()
                if self.pretanh_penalty > 0:
                    excess = (u.abs() - self.pretanh_limit).clamp_min(0.0) if self.pretanh_limit > 0 else u
                    actor_loss = actor_loss + self.pretanh_penalty * q.detach().abs().mean() * excess.pow(2).mean()
            _adam_step(self.actor_opt, actor_loss)
            for critic in self.critics:
                critic.requires_grad_(True)
            _soft_update(self.target_actors + self.target_critics, self.actors + self.critics, self.tau)
        self.num_updates += 1

    def parameters_by_name(self) -> Dict[str, torch.Tensor]:
        if self.td3:
            actors = {f"actor_network_params.{n}": p.detach() for n, p in zip(self._actor_names, self.actors[0].parameters())}
            targets = {f"target_actor_network_params.{n}": p.detach()
                       for n, p in zip(self._actor_names, self.target_actors[0].parameters())}
        else:
            actors = _stacked("actor_network_params", self.actors, self._actor_names)
            targets = _stacked("target_actor_network_params", self.target_actors, self._actor_names)
        return {**actors, **targets, **_stacked("qvalue_network_params", self.critics, self._critic_names),
                **_stacked("target_qvalue_network_params", self.target_critics, self._critic_names)}


class SACReference(ReferenceUpdate):
    """SAC v2 as TorchRL's SACLoss computes it: TanhNormal actor (``NormalParamExtractor``
    head), twin critics with target copies, learned temperature, one backward for the three
    losses (the actor loss sees the critics' values but trains only the actor)."""

    def __init__(self, algorithm: SoftActorCritic) -> None:
        loss = algorithm.loss
        if algorithm.max_grad_norm is not None or loss.loss_function != "l2":
            raise ValueError("the reference implements max_grad_norm=None and loss_function='l2' only")
        head, sampler = loss.actor_network.module
        self.distribution_class = sampler.distribution_class
        self.distribution_kwargs = dict(sampler.distribution_kwargs)
        self.state_key = head.in_keys[0]
        self.gamma = float(loss.value_estimator.gamma)
        self.tau = 1.0 - float(algorithm.target_updater.eps)
        self.target_entropy = float(loss.target_entropy)
        self.actor_prefix = ("module", "0")
        self.actor = plain_network(head, loss.actor_network_params.get(self.actor_prefix))
        self.critics = [plain_network(loss.qvalue_network, p) for p in loss.qvalue_network_params.unbind(0)]
        self.target_critics = [plain_network(loss.qvalue_network, p) for p in loss.target_qvalue_network_params.unbind(0)]
        for net in self.target_critics:
            net.requires_grad_(False)
        self.log_alpha = nn.Parameter(loss.log_alpha.detach().clone())
        lrs = {k: opt.param_groups[0]["lr"] for k, opt in algorithm.optimizers.items()}
        self.optimizers = [torch.optim.Adam(self.actor.parameters(), lr=lrs["actor"]),
                           torch.optim.Adam([p for c in self.critics for p in c.parameters()], lr=lrs["critic"]),
                           torch.optim.Adam([self.log_alpha], lr=lrs["alpha"])]
        self._actor_names = [".".join(k) for k, v in loss.actor_network_params.items(True, True)
                             if isinstance(v, nn.Parameter)]
        self._critic_names = _param_names(loss.qvalue_network_params)

    def batch_from_rows(self, rows: TensorDictBase) -> Batch:
        flat = lambda x: x.reshape(x.shape[0], -1)  # noqa: E731
        return {"state": flat(rows.get(self.state_key)), "action": flat(rows.get("action")),
                "next_state": flat(rows.get(("next", self.state_key))), "reward": rows.get(("next", "reward")).reshape(-1),
                "terminated": rows.get(("next", "terminated")).reshape(-1)}

    def _sample(self, state: torch.Tensor):
        from torchrl.objectives.sac import compute_rsample_log_prob

        loc, scale = self.actor(state)
        return compute_rsample_log_prob(self.distribution_class(loc, scale, **self.distribution_kwargs))

    def update(self, batch: Batch) -> None:
        alpha = self.log_alpha.detach().exp()
        with torch.no_grad():
            next_action, next_log_prob = self._sample(batch["next_state"])
            x = torch.cat([batch["next_state"], next_action], -1)
            # min over the twins of (Q_j - α log π), as SACLoss
            next_value = torch.minimum(self.target_critics[0](x).squeeze(-1) - alpha * next_log_prob,
                                       self.target_critics[1](x).squeeze(-1) - alpha * next_log_prob)
            target = batch["reward"] + self.gamma * (~batch["terminated"]).float() * next_value
        x = torch.cat([batch["state"], batch["action"]], -1)
        critic_loss = sum((critic(x).squeeze(-1) - target) ** 2 for critic in self.critics).mean()
        action, log_prob = self._sample(batch["state"])
        for critic in self.critics:
            critic.requires_grad_(False)
        x = torch.cat([batch["state"], action], -1)
        q = torch.minimum(self.critics[0](x), self.critics[1](x)).squeeze(-1)
        for critic in self.critics:
            critic.requires_grad_(True)
        actor_loss = (alpha * log_prob - q).mean()
        alpha_loss = (-self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
        for opt in self.optimizers:
            opt.zero_grad(set_to_none=True)
        (critic_loss + actor_loss + alpha_loss).backward()
        for opt in self.optimizers:
            opt.step()
        _soft_update(self.target_critics, self.critics, self.tau)

    def parameters_by_name(self) -> Dict[str, torch.Tensor]:
        actor = {f"actor_network_params.{n}": p.detach() for n, p in zip(self._actor_names, self.actor.parameters())}
        return {**actor, "log_alpha": self.log_alpha.detach(),
                **_stacked("qvalue_network_params", self.critics, self._critic_names),
                **_stacked("target_qvalue_network_params", self.target_critics, self._critic_names)}


class PPOReference(ReferenceUpdate):
    """One minibatch step of PPO as TorchRL's ClipPPOLoss computes it (see
    :meth:`ProximalPolicyOptimization.update`): TanhNormal actor (``NormalParamExtractor``
    head), the clipped surrogate on the log-probability of the stored action against the
    stored ``sample_log_prob``, the advantage standardised over the minibatch
    (``normalize_advantage``), the critic's distance to the stored value target times
    ``critic_coeff`` (``loss_critic_type``), the Monte-Carlo entropy bonus if
    ``entropy_coeff > 0`` (one reparameterised draw per row, as TorchRL's ``_get_entropy`` for
    a TanhNormal), one backward, the gradients of both networks clipped together to
    ``max_grad_norm``, one ``Adam`` with the actor's and the critic's learning rates.

    The advantages and value targets are inputs (GAE ran once per epoch over the collector
    batch, before the minibatches), as is the stored behaviour log-probability.
    """

    def __init__(self, algorithm: ProximalPolicyOptimization) -> None:
        loss = algorithm.loss
        if (loss.clip_value is not None or loss.delay_actor or loss.advantage_norm is not None
                or loss.max_importance_ratio is not None or getattr(loss, "_asymmetric_clip", False)
                or loss.normalize_advantage_exclude_dims or loss._entropy_coeff_map is not None):
            raise ValueError("the reference implements ClipPPOLoss without clip_value, delay_actor, advantage_norm, "
                             "max_importance_ratio, asymmetric clipping or per-head entropy coefficients")
        head, sampler = loss.actor_network.module
        self.distribution_class = sampler.distribution_class
        self.distribution_kwargs = dict(sampler.distribution_kwargs)
        self.state_key = head.in_keys[0]
        if list(loss.critic_network.in_keys) != [self.state_key]:
            raise ValueError("the reference needs actor and critic reading one state entry")
        self.keys = loss.tensor_keys
        self.clip_epsilon = float(loss.clip_epsilon)
        self.normalize_advantage = bool(loss.normalize_advantage)
        self.entropy_coeff = float(loss.entropy_coeff) if loss.entropy_bonus else None
        self.samples_mc_entropy = int(loss.samples_mc_entropy)
        self.critic_coeff = float(loss.critic_coeff) if loss._has_critic else None  # None: no critic loss
        self.loss_critic_type = loss.loss_critic_type
        self.max_grad_norm = algorithm.max_grad_norm
        self.actor = plain_network(head, loss.actor_network_params.get(("module", "0")))
        self.critic = plain_network(loss.critic_network, loss.critic_network_params)
        groups = algorithm.optimizers["ppo"].param_groups
        self.optimizer = torch.optim.Adam([{"params": list(self.actor.parameters()), "lr": groups[0]["lr"]},
                                           {"params": list(self.critic.parameters()), "lr": groups[1]["lr"]}])
        self._params = [p for group in self.optimizer.param_groups for p in group["params"]]
        self._actor_names = [".".join(k) for k, v in loss.actor_network_params.items(True, True)
                             if isinstance(v, nn.Parameter)]
        self._critic_names = _param_names(loss.critic_network_params)

    def batch_from_rows(self, rows: TensorDictBase) -> Batch:
        flat = lambda x: x.reshape(x.shape[0], -1)  # noqa: E731
        return {"state": flat(rows.get(self.state_key)), "action": flat(rows.get(self.keys.action)),
                "log_prob": rows.get(self.keys.sample_log_prob).reshape(-1),
                "advantage": rows.get(self.keys.advantage).reshape(-1, 1),
                "value_target": rows.get(self.keys.value_target).reshape(-1, 1)}

    def update(self, batch: Batch) -> None:
        advantage = batch["advantage"]
        if self.normalize_advantage and advantage.numel() > 1:
            advantage = (advantage - advantage.mean()) / advantage.std().clamp_min(torch.finfo(torch.float).resolution)
        loc, scale = self.actor(batch["state"])
        dist = self.distribution_class(loc, scale, **self.distribution_kwargs)
        log_weight = (dist.log_prob(batch["action"]) - batch["log_prob"]).unsqueeze(-1)  # log(pi / pi_old)
        clipped = log_weight.clamp(math.log1p(-self.clip_epsilon), math.log1p(self.clip_epsilon))
        loss = -torch.minimum(log_weight.exp() * advantage, clipped.exp() * advantage).mean()
        if self.entropy_coeff is not None:  # no closed form for a TanhNormal: -E[log pi] from reparameterised draws
            _, draws_log_prob = dist.rsample_and_log_prob((self.samples_mc_entropy,))
            loss = loss + self.entropy_coeff * draws_log_prob.mean(0).mean()
        if self.critic_coeff is not None:
            distance = {"l2": nn.functional.mse_loss, "l1": nn.functional.l1_loss,
                        "smooth_l1": nn.functional.smooth_l1_loss}[self.loss_critic_type]
            loss = loss + self.critic_coeff * distance(batch["value_target"], self.critic(batch["state"]))
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.max_grad_norm is not None:
            nn.utils.clip_grad_norm_(self._params, self.max_grad_norm)
        self.optimizer.step()

    def parameters_by_name(self) -> Dict[str, torch.Tensor]:
        actor = {f"actor_network_params.{n}": p.detach() for n, p in zip(self._actor_names, self.actor.parameters())}
        critic = {f"critic_network_params.{n}": p.detach() for n, p in zip(self._critic_names, self.critic.parameters())}
        return {**actor, **critic}


def make_reference_update(algorithm: Algorithm) -> ReferenceUpdate:
    """The plain-PyTorch update of ``algorithm``, starting from its current weights."""
    if algorithm.name in ("sac_retrace", "trpo"):
        raise ValueError(f"no plain-PyTorch reference for algo {algorithm.name!r}")
    if isinstance(algorithm, DeterministicActorCritic):
        return DeterministicReference(algorithm)
    if isinstance(algorithm, SoftActorCritic):
        return SACReference(algorithm)
    if isinstance(algorithm, ProximalPolicyOptimization):
        return PPOReference(algorithm)
    raise ValueError(f"no plain-PyTorch reference for algo {algorithm.name!r}")
