"""One learning algorithm per ``algo`` config: its loss module, optimisers, target updates and
the update rule (delayed actor updates, PPO epochs), over the run's networks.

=================  ===============================================  ======================
algo               loss                                             replay rows
=================  ===============================================  ======================
``td3``            :class:`~fsc_torchrl.objectives.FastTD3Loss`      1-step
                   (TorchRL's TD3Loss, lean forward), policy delay 2
``sd3``            :class:`~fsc_torchrl.objectives.SD3Loss`          1-step
``two_step_sd3``   ``TwoStepSD3Loss(num_steps=2, operator="max")``   2-step (the paper)
``n_step_sd3``     ``TwoStepSD3Loss(num_steps=n, operator="max")``   n-step
``2sd3``           ``TwoStepSD3Loss(num_steps=2, operator="nstep")`` 2-step
``sac``            :class:`~fsc_torchrl.objectives.FastSACLoss`      1-step
                   (TorchRL's SACLoss, lean forward; TanhNormal)
``sac_retrace``    :class:`~fsc_torchrl.objectives.SACRetraceLoss`   n-step, with the behaviour
                   (SAC, Retrace(lambda) critic targets)            log-probabilities
``ppo``            ``torchrl.objectives.ClipPPOLoss`` + ``GAE``      none (on-policy)
``ppo_tdlambda``   ClipPPOLoss + TorchRL's ``TDLambdaEstimator``     none (on-policy)
``trpo``           :class:`~fsc_torchrl.objectives.TRPOLoss` + GAE   none (on-policy)
                   (natural-gradient step in a KL trust region)
=================  ===============================================  ======================
"""

from __future__ import annotations

import abc
from typing import Dict

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE, TDLambdaEstimator

from ..data.multistep import TRANSITION_VALID_KEY, next_level_key
from ..objectives import (FastClipPPOLoss, FastSACLoss, FastTD3Loss, ForeachSoftUpdate, SACRetraceLoss, SD3Loss, TRPOLoss,
                          TwinActorPolicy, TwoStepSD3Loss)
from .allocator import keep_freed_memory_for_reuse
from .config import ALGOS, DETERMINISTIC, ON_POLICY, STOCHASTIC
from .environment import EnvSpecs
from .networks import make_actor, make_qvalue, make_state_value, make_stochastic_actor


#: actor-loss diagnostics logged as ``actor/<name>`` (:func:`fsc_torchrl.objectives.action_penalty.diagnostics`,
#: :func:`fsc_torchrl.objectives.behaviour_cloning.bc_term`)
ACTOR_DIAGNOSTICS = ("pretanh_abs", "saturated_fraction", "bc_fraction", "bc_error")


def adam(params, lr: float) -> torch.optim.Adam:
    """``torch.optim.Adam(params, lr=lr)`` with the fused kernel: the same update, faster than the
    default per-tensor loop on the CPU (figures: docs/design/measurements.md)."""
    return torch.optim.Adam(params, lr=lr, fused=True)


def _step(optimizer: torch.optim.Optimizer, loss: torch.Tensor, max_grad_norm) -> None:
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if max_grad_norm is not None:
        params = [p for group in optimizer.param_groups for p in group["params"]]
        torch.nn.utils.clip_grad_norm_(params, max_grad_norm)
    optimizer.step()


class Algorithm:
    """What the training loop needs of an algorithm.

    Attributes:
        name: the ``algo.name``.
        family: ``deterministic`` (additive exploration noise), ``stochastic`` or ``on_policy``.
        loss: the TorchRL loss module (holds every trained and target parameter).
        policy: the acting policy without exploration noise (the trained actor(s)).
        num_steps: levels per replay row (``NStepTransitionBuilder(num_steps)``; 0: no replay).
        following_root_keys: root entries of the following steps each row carries (the builder's
            ``following_root_keys``; sac_retrace adds the behaviour log-probability).
        num_updates: gradient updates done (actor delays count from it).
        reward_scale: rewards are multiplied by it before the losses see them (``optim.reward_scale``);
            :meth:`q_value` divides it out again, so value estimates stay in the env's units.
    """

    name: str
    family: str
    loss: torch.nn.Module
    policy: TensorDictModuleBase
    num_steps: int
    optimizers: Dict[str, torch.optim.Optimizer]
    following_root_keys: tuple = ("action",)

    def __init__(self) -> None:
        self.num_updates = 0
        self.reward_scale = 1.0

    @property
    def on_policy(self) -> bool:
        return self.family == ON_POLICY

    def scaled_rewards(self, batch: TensorDictBase) -> TensorDictBase:
        """``batch`` with every ``reward`` entry (each level of a multi-step row) times
        :attr:`reward_scale`: a shallow copy, the caller's tensors (e.g. the replay's) untouched."""
        if self.reward_scale == 1.0:
            return batch
        batch = batch.copy()
        for key in [k for k in batch.keys(True, True) if (k[-1] if isinstance(k, tuple) else k) == "reward"]:
            batch.set(key, batch.get(key) * self.reward_scale)
        return batch

    def q_value(self, td: TensorDictBase) -> torch.Tensor:
        """``[*batch]`` value estimate of the (state, action) pairs in ``td`` (the mean of the
        twin critics; PPO: the state value), for the estimation bias (paper Fig. 6)."""
        loss = self.loss
        params = loss.qvalue_network_params
        values = []
        with torch.no_grad():
            for i in range(params.batch_size[0]):
                with params[i].to_module(loss.qvalue_network):
                    out = loss.qvalue_network(td.select(*loss.qvalue_network.in_keys, strict=False).clone())
                values.append(out.get(loss.tensor_keys.state_action_value).squeeze(-1))
        return torch.stack(values).mean(0) / self.reward_scale

    def state_dict(self) -> dict:
        return {
            "loss": self.loss.state_dict(),
            "optimizers": {k: opt.state_dict() for k, opt in self.optimizers.items()},
            "num_updates": self.num_updates,
        }

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        for key, opt in self.optimizers.items():
            opt.load_state_dict(state["optimizers"][key])
        self.num_updates = int(state["num_updates"])


class ReplayAlgorithm(Algorithm, abc.ABC):
    """An off-policy algorithm: the trainer feeds it batches sampled from the replay buffer
    (PPO instead consumes each collector batch, see :meth:`ProximalPolicyOptimization.update_on_policy`)."""

    @abc.abstractmethod
    def update(self, batch: TensorDictBase) -> Dict[str, float]:
        """One gradient update on a replay batch; returns scalars to log."""


class DeterministicActorCritic(ReplayAlgorithm):
    """TD3 and the SD3 family: a critic step every update, an actor step and a soft target
    update every ``policy_delay`` updates (TD3: 2, the authors' SD3: 1), as in TorchRL's
    sota-implementations/td3 (TorchRL losses leave delays to the training script)."""

    family = DETERMINISTIC

    def __init__(self, name: str, loss, policy, *, num_steps: int, policy_delay: int, lr_actor: float,
                 lr_critic: float, tau: float, max_grad_norm=None) -> None:
        super().__init__()
        if int(policy_delay) != policy_delay or policy_delay < 1:
            raise ValueError(f"algo.policy_delay must be a positive integer, got {policy_delay!r}")
        self.name, self.loss, self.policy, self.num_steps = name, loss, policy, int(num_steps)
        self.policy_delay = int(policy_delay)
        self.max_grad_norm = max_grad_norm
        self.optimizers = {
            "actor": adam(loss.actor_network_params.values(True, True), lr=lr_actor),
            "critic": adam(loss.qvalue_network_params.values(True, True), lr=lr_critic),
        }
        self.target_updater = ForeachSoftUpdate(loss, tau=tau)

    def update(self, batch: TensorDictBase) -> Dict[str, float]:
        batch = self.scaled_rewards(batch)
        value_loss, meta = self.loss.value_loss(batch)
        _step(self.optimizers["critic"], value_loss, self.max_grad_norm)
        out = {
            "loss/qvalue": value_loss.item(),
            "q/pred_value": meta["pred_value"].mean().item(),
            "q/target_value": meta["target_value"].mean().item(),
        }
        if self.num_updates % self.policy_delay == 0:
            actor_loss, actor_meta = self.loss.actor_loss(batch)
            _step(self.optimizers["actor"], actor_loss, self.max_grad_norm)
            self.target_updater.step()
            out["loss/actor"] = actor_loss.item()
            for key in ACTOR_DIAGNOSTICS:  # pre-tanh magnitudes: is the actor saturating?
                if key in actor_meta:
                    out[f"actor/{key}"] = actor_meta[key].item()
        self.num_updates += 1
        return out


class SoftActorCritic(ReplayAlgorithm):
    """SAC with TorchRL's SACLoss (v2: no state-value network; :class:`~fsc_torchrl.objectives.FastSACLoss`),
    learned temperature."""

    family = STOCHASTIC

    def __init__(self, loss, policy, *, lr_actor, lr_critic, lr_alpha, tau, max_grad_norm=None):
        super().__init__()
        self.name, self.loss, self.policy, self.num_steps = "sac", loss, policy, 1
        self.max_grad_norm = max_grad_norm
        self.optimizers = {
            "actor": adam(loss.actor_network_params.values(True, True), lr=lr_actor),
            "critic": adam(loss.qvalue_network_params.values(True, True), lr=lr_critic),
        }
        if isinstance(loss.log_alpha, torch.nn.Parameter):
            self.optimizers["alpha"] = adam([loss.log_alpha], lr=lr_alpha)
        self.target_updater = ForeachSoftUpdate(loss, tau=tau)

    def _optimise(self, total: torch.Tensor) -> None:
        """One backward of the summed losses (the actor loss reads detached critic parameters, so
        each part is trained once), clipped steps of every optimiser, the soft target update."""
        for opt in self.optimizers.values():
            opt.zero_grad(set_to_none=True)
        total.backward()
        for opt in self.optimizers.values():
            if self.max_grad_norm is not None:
                torch.nn.utils.clip_grad_norm_([p for g in opt.param_groups for p in g["params"]], self.max_grad_norm)
            opt.step()
        self.target_updater.step()
        self.num_updates += 1

    def update(self, batch: TensorDictBase) -> Dict[str, float]:
        out = self.loss(self.scaled_rewards(batch))
        self._optimise(out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"])
        return {"loss/qvalue": out["loss_qvalue"].item(), "loss/actor": out["loss_actor"].item(),
                "loss/alpha": out["loss_alpha"].item(), "alpha": out["alpha"].item(), "entropy": out["entropy"].item()}


#: where the collection policy writes the log-probability of its action (the behaviour policy's)
ACTION_LOG_PROB = "action_log_prob"
BEHAVIOUR_LOG_PROB = "behaviour_log_prob"


def rows_to_sequences(rows: TensorDictBase, length: int, log_prob_key: str = ACTION_LOG_PROB) -> tuple:
    """``(sequences [N, length], valid [N, length])`` from ``length``-level replay rows
    (:class:`~fsc_torchrl.data.NStepTransitionBuilder` with ``following_root_keys`` holding the
    action and ``log_prob_key``): step ``k`` is level ``k``'s state, action and behaviour
    log-probability with level ``k + 1``'s reward, flags and next state; ``valid`` is level
    ``k + 1``'s ``transition_valid`` (invalid steps lie after an episode end, zero-filled)."""
    from tensordict import TensorDict

    steps, valid = [], []
    for k in range(length):
        src = rows if k == 0 else rows.get(next_level_key(k))
        nxt = rows.get(next_level_key(k + 1))
        if log_prob_key not in src.keys():
            raise ValueError(f"replay rows lack {log_prob_key!r} at level {k}: sac_retrace needs the behaviour "
                             f"policy's log-probabilities in its rows (collected with the stochastic policy)")
        steps.append(TensorDict({
            "observation": src.get("observation"), "action": src.get("action"),
            BEHAVIOUR_LOG_PROB: src.get(log_prob_key).reshape(rows.batch_size),
            "next": {key: nxt.get(key) for key in ("observation", "reward", "done", "terminated")},
        }, rows.batch_size))
        valid.append(nxt.get(TRANSITION_VALID_KEY).reshape(rows.batch_size))
    return torch.stack(steps, dim=1), torch.stack(valid, dim=1)


class SoftActorCriticRetrace(SoftActorCritic):
    """SAC whose critics regress to Retrace(lambda) targets (:class:`~fsc_torchrl.objectives.SACRetraceLoss`)
    over the ``num_steps`` consecutive transitions of each replay row; the rows carry the
    behaviour policy's log-probability of every action (``following_root_keys``). Invalid steps
    (after an episode end) are masked out of the three losses."""

    def __init__(self, loss: SACRetraceLoss, policy, *, sequence_length: int, **kwargs):
        super().__init__(loss, policy, **kwargs)
        self.name, self.num_steps = "sac_retrace", int(sequence_length)
        self.following_root_keys = ("action", ACTION_LOG_PROB)

    def update(self, batch: TensorDictBase) -> Dict[str, float]:
        sequences, valid = rows_to_sequences(self.scaled_rewards(batch), self.num_steps)
        out = self.loss(sequences)
        weight = valid.to(torch.float32)
        masked = lambda x: (x.reshape(weight.shape) * weight).sum() / weight.sum().clamp_min(1.0)
        losses = {k: masked(out[k]) for k in ("loss_actor", "loss_qvalue", "loss_alpha")}
        self._optimise(sum(losses.values()))
        # reduction="none" leaves alpha and the entropy out of SACLoss's output
        return {"loss/qvalue": losses["loss_qvalue"].item(), "loss/actor": losses["loss_actor"].item(),
                "loss/alpha": losses["loss_alpha"].item(), "alpha": float(self.loss._alpha)}


class ProximalPolicyOptimization(Algorithm):
    """PPO with TorchRL's ClipPPOLoss (:class:`~fsc_torchrl.objectives.FastClipPPOLoss`, its lean
    forward) and GAE, as sota-implementations/ppo: each collector batch gets fresh advantages,
    ``epochs`` passes in shuffled minibatches, and is dropped.

    Its :meth:`update` is one minibatch gradient step of :meth:`update_on_policy` (what
    ``recipes/benchmark.py update=ppo`` times against plain PyTorch).
    """

    family = ON_POLICY

    def __init__(self, loss: ClipPPOLoss, advantage: GAE, policy, *, epochs: int, minibatch_size: int,
                 lr_actor, lr_critic, max_grad_norm=None, device="cpu", name: str = "ppo"):
        super().__init__()
        self.name, self.loss, self.policy, self.num_steps = name, loss, policy, 0
        self.advantage = advantage
        self.epochs, self.minibatch_size = int(epochs), int(minibatch_size)
        self.max_grad_norm = max_grad_norm
        self.device = device
        self.optimizers = {"ppo": adam([
            {"params": list(loss.actor_network_params.values(True, True)), "lr": lr_actor},
            {"params": list(loss.critic_network_params.values(True, True)), "lr": lr_critic},
        ], lr=lr_actor)}

    def update(self, minibatch: TensorDictBase) -> Dict[str, float]:
        """One gradient step on one minibatch of :meth:`update_on_policy`: the loss forward
        (clipped surrogate on the stored action and ``sample_log_prob``, the critic against the
        stored ``value_target``, the entropy bonus if any), one backward of their sum,
        gradients clipped to ``max_grad_norm``, one Adam step.

        ``minibatch``: ``[minibatch_size]`` rows of a collector batch as the collector wrote
        them (``observation``, ``action``, ``loc``, ``scale``, the log-probability, ``next``)
        with the advantage and value target GAE wrote for the epoch. Returns the two losses.
        """
        out = self.loss(minibatch)
        total = out["loss_objective"] + out["loss_critic"]
        if "loss_entropy" in out.keys():
            total = total + out["loss_entropy"]
        _step(self.optimizers["ppo"], total, self.max_grad_norm)
        self.num_updates += 1
        return {"loss/objective": out["loss_objective"].item(), "loss/critic": out["loss_critic"].item()}

    def update_on_policy(self, batch: TensorDictBase) -> Dict[str, float]:
        """``epochs`` passes over one collector batch ``[num_envs, T]``: fresh GAE advantages
        per pass, then one :meth:`update` per shuffled minibatch."""
        from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement

        batch = self.scaled_rewards(batch)
        sums: Dict[str, float] = {}
        count = 0
        # a fresh on-policy buffer per batch: sampled without replacement, never reused
        buffer = ReplayBuffer(storage=LazyTensorStorage(batch.numel(), device=self.device),
                              sampler=SamplerWithoutReplacement(), batch_size=self.minibatch_size)
        for _ in range(self.epochs):
            with torch.no_grad():
                self.advantage(batch)
            buffer.empty()
            buffer.extend(batch.reshape(-1))
            for minibatch in buffer:
                out = self.update(minibatch)
                count += 1
                for key, value in out.items():
                    sums[key] = sums.get(key, 0.0) + value
        return {k: v / max(count, 1) for k, v in sums.items()}

    def q_value(self, td: TensorDictBase) -> torch.Tensor:
        with torch.no_grad():
            return self.loss.critic_network(td.select(*self.loss.critic_network.in_keys).clone()).get(
                "state_value").squeeze(-1) / self.reward_scale


class TrustRegionPolicyOptimization(Algorithm):
    """TRPO (Schulman et al. 2015) with :class:`~fsc_torchrl.objectives.TRPOLoss` and GAE: each
    collector batch gets fresh advantages, one natural-gradient step of the actor on the whole
    batch (conjugate gradient on Fisher-vector products, scaled to the KL radius ``max_kl`` and
    checked by a backtracking line search), then ``critic_epochs`` passes of Adam steps of the
    critic in shuffled minibatches; the batch is then dropped.

    Its :meth:`update` is one policy step and one critic step on the given rows.
    """

    family = ON_POLICY

    def __init__(self, loss: TRPOLoss, advantage: GAE, policy, *, critic_epochs: int, minibatch_size: int,
                 lr_critic, max_grad_norm=None, device="cpu"):
        super().__init__()
        self.name, self.loss, self.policy, self.num_steps = "trpo", loss, policy, 0
        self.advantage = advantage
        self.critic_epochs, self.minibatch_size = int(critic_epochs), int(minibatch_size)
        self.max_grad_norm = max_grad_norm
        self.device = device
        self.optimizers = {"critic": adam(list(loss.critic_network_params.values(True, True)), lr=lr_critic)}

    def _critic_step(self, minibatch: TensorDictBase) -> float:
        loss = self.loss.loss_critic(minibatch)
        _step(self.optimizers["critic"], loss, self.max_grad_norm)
        return loss.item()

    def update(self, rows: TensorDictBase) -> Dict[str, float]:
        """One policy step on ``rows`` (with their ``advantage``, ``value_target`` and the
        collector's ``loc``, ``scale`` and log-probability) and one critic step on them."""
        out = {f"trpo/{k}": v for k, v in self.loss.policy_step(rows).items()}
        out["loss/critic"] = self._critic_step(rows)
        self.num_updates += 1
        return out

    def update_on_policy(self, batch: TensorDictBase) -> Dict[str, float]:
        """One policy step on the collector batch ``[num_envs, T]``, then ``critic_epochs`` passes
        of critic steps over its shuffled minibatches."""
        from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement

        batch = self.scaled_rewards(batch)
        with torch.no_grad():
            self.advantage(batch)
        rows = batch.reshape(-1)
        out = {f"trpo/{k}": v for k, v in self.loss.policy_step(rows).items()}
        buffer = ReplayBuffer(storage=LazyTensorStorage(rows.numel(), device=self.device),
                              sampler=SamplerWithoutReplacement(), batch_size=self.minibatch_size)
        buffer.extend(rows)
        losses = []
        for _ in range(self.critic_epochs):
            losses.extend(self._critic_step(minibatch) for minibatch in buffer)
        self.num_updates += 1
        out["loss/critic"] = sum(losses) / max(len(losses), 1)
        return out

    def q_value(self, td: TensorDictBase) -> torch.Tensor:
        with torch.no_grad():
            return self.loss.critic_network(td.select(*self.loss.critic_network.in_keys).clone()).get(
                "state_value").squeeze(-1) / self.reward_scale


# -- builders ---------------------------------------------------------------------------------------
def _actor_terms(algo_cfg: DictConfig) -> dict:
    """The actor-loss terms of an algo config: the pre-tanh penalty and behaviour cloning (absent: off)."""
    return {"pretanh_penalty": float(algo_cfg.get("pretanh_penalty", 0.0)),
            "pretanh_limit": float(algo_cfg.get("pretanh_limit", 0.0)),
            "bc_weight": algo_cfg.get("bc_weight", 0.0), "bc_q_filter": bool(algo_cfg.get("bc_q_filter", True))}


def _deterministic(cfg: DictConfig, specs: EnvSpecs, guide_bits: int) -> Algorithm:
    algo, net, optim = cfg.algo, cfg.network, cfg.optim
    actor = make_actor(specs.observation_dim, specs.action_spec, net, guide_bits)
    critic = make_qvalue(specs.observation_dim, specs.action_spec, net, guide_bits)
    if algo.name == "td3":
        loss = FastTD3Loss(actor, critic, action_spec=specs.action_spec, policy_noise=algo.policy_noise,
                           noise_clip=algo.noise_clip, loss_function=algo.loss_function,
                           **_actor_terms(algo))
        policy = actor  # TD3Loss keeps the actor's own parameters (no stacking)
    else:
        common = dict(action_spec=specs.action_spec, num_samples=cfg.target_samples, beta=algo.beta,
                      policy_noise=algo.policy_noise, noise_clip=algo.noise_clip,
                      importance_sampling=algo.importance_sampling, loss_function=algo.loss_function,
                      **_actor_terms(algo))
        if algo.name == "sd3":
            loss = SD3Loss(actor, critic, **common)
        else:
            loss = TwoStepSD3Loss(actor, critic, num_steps=algo.num_steps, operator=algo.operator, **common)
        policy = TwinActorPolicy(loss)  # the twin actors live stacked in the loss
    loss.make_value_estimator(gamma=optim.gamma)
    return DeterministicActorCritic(algo.name, loss, policy, num_steps=algo.num_steps, policy_delay=algo.policy_delay,
                                    lr_actor=optim.lr_actor, lr_critic=optim.lr_critic, tau=optim.tau,
                                    max_grad_norm=optim.max_grad_norm)


def _sac(cfg: DictConfig, specs: EnvSpecs, guide_bits: int) -> Algorithm:
    algo, net, optim = cfg.algo, cfg.network, cfg.optim
    if algo.name == "sac_retrace":
        return _sac_retrace(cfg, specs)
    actor = make_stochastic_actor(specs.observation_dim, specs.action_spec, net)
    critic = make_qvalue(specs.observation_dim, specs.action_spec, net)
    loss = FastSACLoss(actor, critic, num_qvalue_nets=2, loss_function=algo.loss_function, alpha_init=algo.alpha_init,
                       fixed_alpha=algo.fixed_alpha, target_entropy=algo.target_entropy, action_spec=specs.action_spec)
    loss.make_value_estimator(gamma=optim.gamma)
    return SoftActorCritic(loss, actor, lr_actor=optim.lr_actor, lr_critic=optim.lr_critic, lr_alpha=algo.lr_alpha,
                           tau=optim.tau, max_grad_norm=optim.max_grad_norm)


def _sac_retrace(cfg: DictConfig, specs: EnvSpecs) -> Algorithm:
    algo, net, optim = cfg.algo, cfg.network, cfg.optim
    # the collection policy writes its log-probability: Retrace's importance weights need it
    actor = make_stochastic_actor(specs.observation_dim, specs.action_spec, net, return_log_prob=True)
    critic = make_qvalue(specs.observation_dim, specs.action_spec, net)
    loss = SACRetraceLoss(actor, critic, lmbda=algo.retrace_lambda, truncation=algo.truncation, num_qvalue_nets=2,
                          loss_function=algo.loss_function, alpha_init=algo.alpha_init, fixed_alpha=algo.fixed_alpha,
                          target_entropy=algo.target_entropy, action_spec=specs.action_spec, reduction="none")
    loss.make_value_estimator(gamma=optim.gamma)
    return SoftActorCriticRetrace(loss, actor, sequence_length=algo.num_steps, lr_actor=optim.lr_actor,
                                  lr_critic=optim.lr_critic, lr_alpha=algo.lr_alpha, tau=optim.tau,
                                  max_grad_norm=optim.max_grad_norm)


def _ppo(cfg: DictConfig, specs: EnvSpecs, guide_bits: int) -> Algorithm:
    algo, net, optim = cfg.algo, cfg.network, cfg.optim
    actor = make_stochastic_actor(specs.observation_dim, specs.action_spec, net, return_log_prob=True)
    critic = make_state_value(specs.observation_dim, net)
    # TorchRL's ClipPPOLoss with the lean forward pass (same keys, state dict and math)
    loss = FastClipPPOLoss(actor, critic, clip_epsilon=algo.clip_epsilon, entropy_bonus=algo.entropy_coeff > 0,
                           entropy_coeff=algo.entropy_coeff, critic_coeff=algo.critic_coeff,
                           loss_critic_type=algo.loss_critic_type, normalize_advantage=algo.normalize_advantage)
    kind = algo.get("advantage", "gae")
    if kind not in ("gae", "td_lambda"):
        raise ValueError(f"unknown algo.advantage {kind!r} for algo={algo.name}; valid: ['gae', 'td_lambda']")
    if kind == "td_lambda":  # algo=ppo_tdlambda: TorchRL's TD(lambda) estimator
        advantage = TDLambdaEstimator(gamma=optim.gamma, lmbda=algo.td_lambda, value_network=critic)
    else:
        advantage = GAE(gamma=optim.gamma, lmbda=algo.gae_lambda, value_network=critic, average_gae=False)
    max_norm = algo.max_grad_norm if optim.max_grad_norm is None else optim.max_grad_norm
    return ProximalPolicyOptimization(loss, advantage, actor, epochs=algo.epochs, minibatch_size=algo.minibatch_size,
                                      lr_actor=optim.lr_actor, lr_critic=optim.lr_critic, max_grad_norm=max_norm,
                                      device=cfg.device, name=algo.name)


def _trpo(cfg: DictConfig, specs: EnvSpecs, guide_bits: int) -> Algorithm:
    algo, net, optim = cfg.algo, cfg.network, cfg.optim
    actor = make_stochastic_actor(specs.observation_dim, specs.action_spec, net, return_log_prob=True)
    critic = make_state_value(specs.observation_dim, net)
    loss = TRPOLoss(actor, critic, max_kl=algo.max_kl, cg_iters=algo.cg_iters, cg_damping=algo.cg_damping,
                    backtrack_coeff=algo.backtrack_coeff, max_backtracks=algo.max_backtracks,
                    critic_coeff=algo.critic_coeff, loss_critic_type=algo.loss_critic_type,
                    normalize_advantage=algo.normalize_advantage)
    advantage = GAE(gamma=optim.gamma, lmbda=algo.gae_lambda, value_network=critic, average_gae=False)
    max_norm = algo.max_grad_norm if optim.max_grad_norm is None else optim.max_grad_norm
    return TrustRegionPolicyOptimization(loss, advantage, actor, critic_epochs=algo.critic_epochs,
                                         minibatch_size=algo.minibatch_size, lr_critic=optim.lr_critic,
                                         max_grad_norm=max_norm, device=cfg.device)


def _on_policy(cfg: DictConfig, specs: EnvSpecs, guide_bits: int) -> Algorithm:
    return _trpo(cfg, specs, guide_bits) if cfg.algo.name == "trpo" else _ppo(cfg, specs, guide_bits)


_BUILDERS = {DETERMINISTIC: _deterministic, STOCHASTIC: _sac, ON_POLICY: _on_policy}


def make_algorithm(cfg: DictConfig, specs: EnvSpecs) -> Algorithm:
    """The algorithm of ``cfg.algo`` over networks sized by ``specs`` (on ``cfg.device``).

    Also applies :func:`~fsc_torchrl.training.allocator.keep_freed_memory_for_reuse` to the
    process (the updates' large temporaries are then reused instead of being page-faulted in
    anew at every update).
    """
    keep_freed_memory_for_reuse()
    if cfg.algo.name not in ALGOS:
        raise ValueError(f"unknown algo {cfg.algo.name!r}; valid: {list(ALGOS)}")
    family = cfg.algo.get("family")
    if family not in _BUILDERS:
        raise ValueError(f"algo {cfg.algo.name!r} has unknown family {family!r}; valid: {sorted(_BUILDERS)}")
    guide_bits = int(cfg.fedg.num_bits) if cfg.fedg.enabled else 0
    algorithm = _BUILDERS[family](cfg, specs, guide_bits)
    algorithm.reward_scale = float(cfg.optim.get("reward_scale", 1.0))
    algorithm.loss.to(cfg.device)
    return algorithm
