"""Trust region policy optimisation (Schulman et al. 2015) for continuous actions.

Why this module: TorchRL 0.14.1 ships no TRPO (``grep -ri trpo`` over the installed
``torchrl`` package finds nothing). Its :class:`~torchrl.objectives.PPOLoss` family gives the
surrogate and the critic regression, but TRPO's policy update is not a gradient step on a loss: it
is a natural-gradient step (conjugate gradient on Fisher-vector products) scaled to a KL trust
region and checked by a backtracking line search. :class:`TRPOLoss` keeps PPOLoss's conventions
(a ``ProbabilisticActor`` and a state-value critic made functional with ``convert_to_functional``,
the same ``tensor_keys`` and ``set_keys``, the critic loss with ``critic_coeff`` /
``loss_critic_type``, an optional value estimator for a missing advantage) and adds the update as
:meth:`TRPOLoss.policy_step`. The critic is trained by the caller with ordinary gradient steps on
``loss_critic``.

The old policy is read from the batch: the log-probability of the stored action
(``tensor_keys.sample_log_prob``) and, when the actor writes them (the project's
:func:`~fsc_torchrl.training.networks.make_stochastic_actor` writes ``loc`` and ``scale``), the
parameters of its distribution, which give the exact KL(old || new) (for ``TanhNormal`` the KL of
the pre-tanh Normals: the squashing is the same bijection for both).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Dict, Optional, Sequence, Tuple

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import composite_lp_aggregate, ProbabilisticTensorDictModule, TensorDictModule
from tensordict.utils import NestedKey
from torch.nn.utils import parameters_to_vector
from torchrl._utils import _standardize
from torchrl.objectives.common import LossModule
from torchrl.objectives.utils import dispatch_value_estimator, distance_loss, ValueEstimators

__all__ = ["TRPOLoss", "conjugate_gradient"]

_CRITIC_LOSSES = ("l1", "l2", "smooth_l1")


def conjugate_gradient(fvp: Callable[[torch.Tensor], torch.Tensor], b: torch.Tensor, iters: int = 10,
                       residual_tol: float = 1e-10) -> Tuple[torch.Tensor, torch.Tensor]:
    """Solve ``A x = b`` for a symmetric positive definite ``A`` given only ``v -> A v``.

    TRPO never forms the Fisher matrix; it needs ``F^-1 g`` from Fisher-vector products, which is
    what conjugate gradient gives in a few products (``iters``; exact after ``len(b)`` in exact
    arithmetic).

    Parameters
    ----------
    fvp : callable
        ``v -> A v`` for a 1-D tensor ``v`` shaped like ``b``.
    b : torch.Tensor
        1-D right-hand side.
    iters : int
        Maximum number of iterations (products with ``A``).
    residual_tol : float
        Stop once the residual norm ``||b - A x||`` is at most this.

    Returns
    -------
    x : torch.Tensor
        The approximate solution (zeros for ``b = 0``).
    residual : torch.Tensor
        Scalar ``||b - A x||`` as tracked by the recursion.

    Notes
    -----
    Stops early, keeping the last iterate, if a search direction has non-positive curvature
    ``p^T A p <= 0`` (``A`` not positive definite along it).
    """
    if iters < 1:
        raise ValueError(f"iters must be >= 1, got {iters!r}")
    b = b.detach()
    x = torch.zeros_like(b)
    r = b.clone()
    p = b.clone()
    rr = r.dot(r)
    for _ in range(int(iters)):
        if rr.sqrt() <= residual_tol:
            break
        ap = fvp(p).detach()
        curvature = p.dot(ap)
        if not torch.isfinite(curvature) or curvature <= 0:
            break
        alpha = rr / curvature
        x = x + alpha * p
        r = r - alpha * ap
        rr_new = r.dot(r)
        p = r + (rr_new / rr) * p
        rr = rr_new
    return x, rr.sqrt()


def _assign_flat(leaves: Sequence[torch.Tensor], vector: torch.Tensor) -> None:
    """Copy ``vector`` into ``leaves`` in place (same tensors, same storage: the actor module
    that shares them sees the new values; ``vector_to_parameters`` rebinds ``.data`` instead)."""
    offset = 0
    with torch.no_grad():
        for leaf in leaves:
            n = leaf.numel()
            leaf.copy_(vector[offset:offset + n].view_as(leaf))
            offset += n


def _flat(grads: Sequence[Optional[torch.Tensor]], leaves: Sequence[torch.Tensor]) -> torch.Tensor:
    """Concatenate gradients (zeros for leaves the output does not depend on)."""
    return torch.cat([(torch.zeros_like(leaf) if g is None else g).reshape(-1) for g, leaf in zip(grads, leaves)])


class TRPOLoss(LossModule):
    """TRPO: the surrogate and critic losses, and the natural-gradient policy update.

    Parameters
    ----------
    actor_network : ProbabilisticActor
        Stochastic policy with one action (e.g. :func:`~fsc_torchrl.training.networks.make_stochastic_actor`).
        Its ``log_prob_keys`` / ``dist_sample_keys`` set ``sample_log_prob`` / ``action``, as in PPOLoss.
    critic_network : TensorDictModule, optional
        State-value network writing ``tensor_keys.value``. Without it there is no ``loss_critic``
        and the batch must hold the advantage.
    max_kl : float
        Trust region ``delta``: the accepted step keeps the mean KL(old || new) at most this.
    cg_iters : int
        Conjugate-gradient iterations for ``F x = g``.
    cg_damping : float
        ``lambda`` in the damped Fisher ``F + lambda I`` (keeps CG well posed).
    cg_residual_tol : float
        CG stops early below this residual norm.
    backtrack_coeff : float
        Line-search shrink factor in (0, 1).
    max_backtracks : int
        Step sizes tried (``1, c, c^2, ...``) before the step is rejected.
    critic_coeff : float
        Weight of ``loss_critic``.
    loss_critic_type : {"smooth_l1", "l2", "l1"}
        Critic regression loss, as in PPOLoss.
    normalize_advantage : bool
        Standardise the advantage over the batch (as PPOLoss, no excluded dims).
    log_explained_variance : bool
        Add the critic's ``explained_variance`` to the forward output.

    Notes
    -----
    ``forward`` returns ``loss_objective`` (``-mean(ratio * advantage)``, ratio ``exp(logp_new -
    logp_old)``, no clipping), ``loss_critic`` (``critic_coeff`` times the mean regression loss
    to ``value_target``), ``kl_approx`` (mean KL(old || new) from the stored distribution
    parameters when the batch holds them and the KL is analytic, else the estimate
    ``mean(logp_old - logp_new)``) and, optionally, ``explained_variance``. The policy is updated
    by :meth:`policy_step`, not by a gradient on ``loss_objective``.
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable tensordict keys (``loss.set_keys(...)``), PPOLoss's set.

        Attributes
        ----------
        advantage, value_target, value : NestedKey
            Advantage, critic target, and the critic's output key.
        sample_log_prob : NestedKey
            Log-probability of the stored action under the old policy (default from the actor).
        action : NestedKey
            The stored action.
        reward, done, terminated : NestedKey
            For the value estimator (when the advantage is not in the batch).
        """

        advantage: NestedKey = "advantage"
        value_target: NestedKey = "value_target"
        value: NestedKey = "state_value"
        sample_log_prob: Optional[NestedKey] = None
        action: NestedKey = "action"
        reward: NestedKey = "reward"
        done: NestedKey = "done"
        terminated: NestedKey = "terminated"

        def __post_init__(self):
            if self.sample_log_prob is None:
                self.sample_log_prob = "sample_log_prob" if composite_lp_aggregate(nowarn=True) else "action_log_prob"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    actor_network: TensorDictModule
    critic_network: TensorDictModule
    actor_network_params: TensorDictParams
    critic_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    target_critic_network_params: TensorDictParams
    default_value_estimator = ValueEstimators.GAE
    SUPPORTED_VALUE_ESTIMATORS = (ValueEstimators.TD0, ValueEstimators.TD1, ValueEstimators.TDLambda,
                                  ValueEstimators.GAE)

    def __init__(self, actor_network, critic_network=None, *, max_kl: float = 0.01, cg_iters: int = 10,
                 cg_damping: float = 0.1, cg_residual_tol: float = 1e-10, backtrack_coeff: float = 0.8,
                 max_backtracks: int = 10, critic_coeff: float = 1.0, loss_critic_type: str = "smooth_l1",
                 normalize_advantage: bool = False, log_explained_variance: bool = True) -> None:
        if not (isinstance(max_kl, (int, float)) and math.isfinite(max_kl) and max_kl > 0):
            raise ValueError(f"max_kl must be a positive finite number, got {max_kl!r}")
        if isinstance(cg_iters, bool) or not isinstance(cg_iters, int) or cg_iters < 1:
            raise ValueError(f"cg_iters must be an integer >= 1, got {cg_iters!r}")
        if not (isinstance(cg_damping, (int, float)) and math.isfinite(cg_damping) and cg_damping >= 0):
            raise ValueError(f"cg_damping must be a finite number >= 0, got {cg_damping!r}")
        if not (isinstance(cg_residual_tol, (int, float)) and cg_residual_tol >= 0):
            raise ValueError(f"cg_residual_tol must be >= 0, got {cg_residual_tol!r}")
        if not (isinstance(backtrack_coeff, (int, float)) and 0 < backtrack_coeff < 1):
            raise ValueError(f"backtrack_coeff must lie in (0, 1), got {backtrack_coeff!r}")
        if isinstance(max_backtracks, bool) or not isinstance(max_backtracks, int) or max_backtracks < 1:
            raise ValueError(f"max_backtracks must be an integer >= 1, got {max_backtracks!r}")
        if not (isinstance(critic_coeff, (int, float)) and math.isfinite(critic_coeff) and critic_coeff >= 0):
            raise ValueError(f"critic_coeff must be a finite number >= 0, got {critic_coeff!r}")
        if loss_critic_type not in _CRITIC_LOSSES:
            raise ValueError(f"loss_critic_type must be one of {_CRITIC_LOSSES}, got {loss_critic_type!r}")
        self._in_keys = None
        super().__init__()
        self.convert_to_functional(actor_network, "actor_network")
        if critic_network is not None:
            self.convert_to_functional(critic_network, "critic_network")
        else:
            self.critic_network = None
            self.critic_network_params = None
            self.target_critic_network_params = None
        self.max_kl = float(max_kl)
        self.cg_iters = int(cg_iters)
        self.cg_damping = float(cg_damping)
        self.cg_residual_tol = float(cg_residual_tol)
        self.backtrack_coeff = float(backtrack_coeff)
        self.max_backtracks = int(max_backtracks)
        self.loss_critic_type = loss_critic_type
        self.normalize_advantage = bool(normalize_advantage)
        self.log_explained_variance = bool(log_explained_variance)
        self.reduction = "mean"
        device = next(iter(self.actor_network_params.values(True, True))).device
        self.register_coeff_buffer("critic_coeff", float(critic_coeff), device=device)
        # the old policy's distribution parameters: the inputs of the actor's last probabilistic module
        dist_modules = [m for m in self.actor_network.modules() if isinstance(m, ProbabilisticTensorDictModule)]
        self._dist_param_keys = list(dist_modules[-1].in_keys) if dist_modules else []
        log_prob_keys = getattr(self.actor_network, "log_prob_keys", None)
        action_keys = getattr(self.actor_network, "dist_sample_keys", None)
        if log_prob_keys and action_keys:
            if len(log_prob_keys) > 1 or len(action_keys) > 1:
                raise ValueError(f"TRPOLoss supports a single action, got the actor's log-prob keys {log_prob_keys}")
            self.set_keys(sample_log_prob=log_prob_keys[0], action=action_keys[0])

    @property
    def functional(self) -> bool:
        return True

    # -- keys ---------------------------------------------------------------------------------------
    def _set_in_keys(self) -> None:
        keys = list(self.actor_network.in_keys)
        if self.critic_network is not None:
            keys += list(self.critic_network.in_keys)
        keys += [self.tensor_keys.action, self.tensor_keys.sample_log_prob, self.tensor_keys.advantage,
                 self.tensor_keys.value_target, *self._dist_param_keys]
        self._in_keys = list(dict.fromkeys(keys))

    @property
    def in_keys(self):
        if self._in_keys is None:
            self._set_in_keys()
        return self._in_keys

    @property
    def out_keys(self):
        keys = ["loss_objective", "kl_approx"]
        if self.critic_network is not None:
            keys.append("loss_critic")
            if self.log_explained_variance:
                keys.append("explained_variance")
        return keys

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        if getattr(self, "_value_estimator", None) is not None:
            self._value_estimator.set_keys(advantage=self.tensor_keys.advantage,
                                           value_target=self.tensor_keys.value_target,
                                           value=self.tensor_keys.value, reward=self.tensor_keys.reward,
                                           done=self.tensor_keys.done, terminated=self.tensor_keys.terminated)
        self._set_in_keys()

    def make_value_estimator(self, value_type: ValueEstimators = None, **hyperparams):
        """The estimator that writes the advantage when a batch lacks it (default GAE), as PPOLoss."""
        value_type, hp = self._prepare_value_estimator_kwargs(value_type, **hyperparams)
        if value_type is None:
            return self
        dispatch_value_estimator(self, value_type, supported=self.SUPPORTED_VALUE_ESTIMATORS,
                                 tensor_keys={"advantage": self.tensor_keys.advantage,
                                              "value": self.tensor_keys.value,
                                              "value_target": self.tensor_keys.value_target,
                                              "reward": self.tensor_keys.reward, "done": self.tensor_keys.done,
                                              "terminated": self.tensor_keys.terminated}, **hp)
        return self

    # -- pieces -------------------------------------------------------------------------------------
    def policy_parameters(self) -> list:
        """The actor's trainable leaves (``actor_network_params``, buffers such as an observation
        normaliser's excluded), in the order of the flat vectors :meth:`policy_step` uses."""
        return [p for p in self.actor_network_params.values(True, True) if p.requires_grad]

    def _advantage(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The (optionally standardised) advantage; the value estimator writes it into
        ``tensordict`` (a shallow copy of the caller's) when it is missing."""
        advantage = tensordict.get(self.tensor_keys.advantage, None)
        if advantage is None:
            if self.critic_network is None:
                raise KeyError(f"the key {self.tensor_keys.advantage} was not found in the input and the loss "
                               "has no critic to estimate it")
            with torch.no_grad():
                self.value_estimator(tensordict, params=self.critic_network_params.detach(),
                                     target_params=self.target_critic_network_params)
            advantage = tensordict.get(self.tensor_keys.advantage)
        advantage = advantage.detach()
        if self.normalize_advantage and advantage.numel() > 1:
            advantage = _standardize(advantage)
        return advantage

    def _stored(self, tensordict: TensorDictBase) -> Tuple[torch.Tensor, torch.Tensor]:
        """The stored action and its old log-probability (neither may require grad)."""
        action = tensordict.get(self.tensor_keys.action, None)
        log_prob = tensordict.get(self.tensor_keys.sample_log_prob, None)
        if action is None or log_prob is None:
            missing = self.tensor_keys.action if action is None else self.tensor_keys.sample_log_prob
            raise KeyError(f"the key {missing} was not found in the input tensordict")
        if action.requires_grad or log_prob.requires_grad:
            raise RuntimeError("the stored action and log-probability must not require grad")
        return action, log_prob

    def _current_dist(self, tensordict: TensorDictBase) -> torch.distributions.Distribution:
        """The actor's distribution under ``actor_network_params`` (run on a shallow copy, so the
        stored distribution parameters of the old policy stay untouched)."""
        with self.actor_network_params.to_module(self.actor_network, preserve_module_state=False):
            return self.actor_network.get_dist(tensordict.copy())

    def _stored_dist(self, tensordict: TensorDictBase) -> Optional[torch.distributions.Distribution]:
        """The old policy's distribution from the stored parameters (``loc``, ``scale``), or None."""
        if not self._dist_param_keys or any(tensordict.get(k, None) is None for k in self._dist_param_keys):
            return None
        build = getattr(self.actor_network, "build_dist_from_params", None)
        if build is None:
            return None
        with torch.no_grad():
            return build(tensordict.select(*self._dist_param_keys))

    def _surrogate(self, tensordict, dist, advantage, action, old_log_prob) -> Tuple[torch.Tensor, torch.Tensor]:
        """``mean(exp(logp - logp_old) * advantage)`` and ``logp``."""
        log_prob = dist.log_prob(action)
        log_weight = (log_prob - old_log_prob).unsqueeze(-1)
        if advantage.shape != log_weight.shape:
            raise ValueError(f"advantage of shape {tuple(advantage.shape)} does not match the log-weight "
                             f"{tuple(log_weight.shape)} (expected [*batch, 1])")
        return self._reduce_loss(log_weight.exp() * advantage, tensordict), log_prob

    def _mean_kl(self, tensordict, old_dist, dist, old_log_prob, log_prob) -> torch.Tensor:
        """Mean KL(old || new): analytic when ``old_dist`` is given and the pair has a registered
        KL, else the estimate ``mean(logp_old - logp_new)`` over the stored actions."""
        kl = None
        if old_dist is not None:
            try:
                kl = torch.distributions.kl_divergence(old_dist, dist)
            except NotImplementedError:
                kl = None
            if kl is not None and kl.shape != log_prob.shape:
                kl = None
        if kl is None:
            kl = old_log_prob - log_prob
        return self._reduce_loss(kl, tensordict)

    def _trust_region_kl(self, tensordict) -> Tuple[torch.distributions.Distribution, Callable]:
        """The reference distribution of :meth:`policy_step` (stored parameters, else the current
        policy's, detached) and ``dist, logp -> mean KL`` against it."""
        old_dist = self._stored_dist(tensordict)
        if old_dist is None:
            with torch.no_grad():
                old_dist = self._current_dist(tensordict)
        _, old_log_prob = self._stored(tensordict)
        return old_dist, (lambda dist, log_prob: self._mean_kl(tensordict, old_dist, dist, old_log_prob, log_prob))

    @staticmethod
    def _fvp_from_kl(kl: torch.Tensor, leaves: Sequence[torch.Tensor], damping: float) -> Callable:
        """``v -> (H + damping I) v`` with ``H`` the Hessian of ``kl`` in ``leaves`` (double
        backprop: the KL gradient is built once with ``create_graph``, each product is a second
        backward through it)."""
        grads = torch.autograd.grad(kl, leaves, create_graph=True, allow_unused=True)
        used = [(g, leaf) for g, leaf in zip(grads, leaves) if g is not None]
        flat_grad = torch.cat([g.reshape(-1) for g, _ in used]) if used else None

        def fvp(v: torch.Tensor) -> torch.Tensor:
            if flat_grad is None:
                return damping * v
            hv = torch.autograd.grad(flat_grad.dot(v.detach()), [leaf for _, leaf in used], retain_graph=True,
                                     allow_unused=True)
            it = iter(hv)
            full = [next(it) if g is not None else None for g in grads]
            return _flat(full, leaves).detach() + damping * v
        return fvp

    def fisher_vector_product(self, tensordict: TensorDictBase, damping: Optional[float] = None) -> Callable:
        """``v -> (F + damping I) v`` at the current parameters, ``F`` the Hessian of the mean
        KL(old || new) that :meth:`policy_step` uses (``damping`` defaults to ``cg_damping``);
        ``v`` is flat over :meth:`policy_parameters`."""
        td = tensordict.copy()
        action, _ = self._stored(td)
        _, mean_kl = self._trust_region_kl(td)
        dist = self._current_dist(td)
        kl = mean_kl(dist, dist.log_prob(action))
        return self._fvp_from_kl(kl, self.policy_parameters(), self.cg_damping if damping is None else float(damping))

    # -- losses -------------------------------------------------------------------------------------
    def _critic_terms(self, tensordict: TensorDictBase) -> Tuple[torch.Tensor, torch.Tensor]:
        target = tensordict.get(self.tensor_keys.value_target, None)
        if target is None:
            raise KeyError(f"the key {self.tensor_keys.value_target} was not found in the input tensordict")
        with self.critic_network_params.to_module(self.critic_network, preserve_module_state=False):
            value = self.critic_network(tensordict.copy()).get(self.tensor_keys.value, None)
        if value is None:
            raise KeyError(f"the critic did not write {self.tensor_keys.value}")
        loss = self.critic_coeff * self._reduce_loss(distance_loss(target, value, self.loss_critic_type), tensordict)
        with torch.no_grad():
            tgt, pred = target.detach(), value.detach()
            eps = torch.finfo(tgt.dtype).eps
            explained = 1.0 - torch.var(tgt - pred, correction=0, dim=0) / (torch.var(tgt, correction=0, dim=0) + eps)
        return loss, explained

    def loss_critic(self, tensordict: TensorDictBase) -> torch.Tensor:
        """``critic_coeff * mean(loss_critic_type(value_target, V(s)))``: the caller's critic loss."""
        if self.critic_network is None:
            raise RuntimeError("TRPOLoss was built without a critic_network")
        return self._critic_terms(tensordict)[0]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """``loss_objective``, ``kl_approx``, ``loss_critic`` (and ``explained_variance``)."""
        td = tensordict.copy()
        advantage = self._advantage(td)
        action, old_log_prob = self._stored(td)
        dist = self._current_dist(td)
        surrogate, log_prob = self._surrogate(td, dist, advantage, action, old_log_prob)
        with torch.no_grad():
            kl = self._mean_kl(td, self._stored_dist(td), dist, old_log_prob, log_prob)
        out = {"loss_objective": -surrogate, "kl_approx": kl.detach()}
        if self.critic_network is not None:
            loss_critic, explained = self._critic_terms(td)
            out["loss_critic"] = loss_critic
            if self.log_explained_variance:
                out["explained_variance"] = explained
        return TensorDict(out, batch_size=torch.Size([]))

    # -- the update ---------------------------------------------------------------------------------
    def policy_step(self, tensordict: TensorDictBase) -> Dict[str, float]:
        """One TRPO update of the actor on a batch, in place in ``actor_network_params``.

        Computes the surrogate's gradient ``g``, solves ``(F + cg_damping I) x = g`` by
        :func:`conjugate_gradient` with Fisher-vector products of the mean KL(old || new), scales
        ``x`` to the trust region (``sqrt(2 max_kl / x^T F x)``) and backtracks
        (``backtrack_coeff``, ``max_backtracks``) to the first step whose mean KL is at most
        ``max_kl`` and whose surrogate improves; without one the parameters are restored exactly.

        The old policy is the stored distribution parameters when the batch has them, else the
        current policy at the start of the step (the same when the batch was just collected with
        it). Call it once per collected batch; train the critic separately on ``loss_critic``.

        Parameters
        ----------
        tensordict : TensorDictBase
            Batch with the observations, the stored action and its log-probability, the
            advantage (or what the value estimator needs), optionally ``loc`` / ``scale``.

        Returns
        -------
        dict of str to float
            ``kl`` (mean KL(old || policy after the step)), ``surrogate_improvement`` (0 when
            rejected), ``step_fraction`` (accepted fraction of the full step, 0 when rejected),
            ``cg_residual`` (``||g - (F + damping I) x||``), ``expected_improvement`` (``g^T`` full step).
        """
        td = tensordict.copy()
        advantage = self._advantage(td)
        action, old_log_prob = self._stored(td)
        leaves = self.policy_parameters()
        start = parameters_to_vector(leaves).detach().clone()
        _, mean_kl = self._trust_region_kl(td)

        dist = self._current_dist(td)
        surrogate, log_prob = self._surrogate(td, dist, advantage, action, old_log_prob)
        kl = mean_kl(dist, log_prob)
        result = {"kl": float(kl.detach()), "surrogate_improvement": 0.0, "step_fraction": 0.0,
                  "cg_residual": 0.0, "expected_improvement": 0.0}
        grad = _flat(torch.autograd.grad(surrogate, leaves, retain_graph=True, allow_unused=True), leaves).detach()
        if not torch.isfinite(grad).all() or not grad.abs().max() > 0:
            return result  # nothing to improve (e.g. a zero advantage): the parameters are untouched
        fvp = self._fvp_from_kl(kl, leaves, self.cg_damping)
        x, residual = conjugate_gradient(fvp, grad, self.cg_iters, self.cg_residual_tol)
        result["cg_residual"] = float(residual)
        curvature = x.dot(fvp(x))
        del fvp  # frees the double-backprop graph before the line search
        if not torch.isfinite(curvature) or curvature <= 0:
            return result
        full_step = torch.sqrt(2.0 * self.max_kl / curvature) * x
        result["expected_improvement"] = float(grad.dot(full_step))
        surrogate_old = surrogate.detach()

        fraction = 1.0
        with torch.no_grad():
            for _ in range(self.max_backtracks):
                _assign_flat(leaves, start + fraction * full_step)
                new_dist = self._current_dist(td)
                new_surrogate, new_log_prob = self._surrogate(td, new_dist, advantage, action, old_log_prob)
                new_kl = mean_kl(new_dist, new_log_prob)
                improvement = new_surrogate - surrogate_old
                if (torch.isfinite(new_kl) and torch.isfinite(improvement) and new_kl <= self.max_kl
                        and improvement > 0):
                    result.update(kl=float(new_kl), surrogate_improvement=float(improvement), step_fraction=fraction)
                    return result
                fraction *= self.backtrack_coeff
        _assign_flat(leaves, start)
        return result
