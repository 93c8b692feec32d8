"""TRPOLoss: conjugate gradient, Fisher-vector products, the trust-region step, the critic loss."""

import re

import pytest
import torch
import torch.nn.functional as F
from omegaconf import OmegaConf
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import ProbabilisticActor, TanhNormal
from torchrl.objectives.value import GAE

from fsc_torchrl.objectives.trpo import conjugate_gradient, TRPOLoss
from fsc_torchrl.training.networks import make_state_value, make_stochastic_actor

pytestmark = pytest.mark.usefixtures("one_torch_thread")

OBS, ACT, N = 3, 2, 256
NET = OmegaConf.create({"hidden": [16], "activation": "tanh"})


def _project_nets(seed=0):
    torch.manual_seed(seed)
    spec = Bounded(low=-torch.ones(ACT), high=torch.ones(ACT), shape=(ACT,))
    return make_stochastic_actor(OBS, spec, NET, return_log_prob=True), make_state_value(OBS, NET)


def _batch(actor, n=N, seed=1):
    """Observations, actions drawn from the current policy with their log-prob / loc / scale,
    random advantages and value targets."""
    torch.manual_seed(seed)
    td = TensorDict({"observation": torch.randn(n, OBS)}, [n])
    with torch.no_grad():
        actor(td)
    td["advantage"] = torch.randn(n, 1)
    td["value_target"] = torch.randn(n, 1)
    return td


def _flat_params(loss):
    return torch.cat([p.detach().reshape(-1) for p in loss.policy_parameters()]).clone()


def _normal_kl(loc0, scale0, loc1, scale1):
    """Mean over rows of KL(N0 || N1), summed over action dims (= KL of the TanhNormals)."""
    kl = torch.log(scale1 / scale0) + (scale0 ** 2 + (loc0 - loc1) ** 2) / (2 * scale1 ** 2) - 0.5
    return kl.sum(-1).mean()


def _surrogate(actor, td):
    with torch.no_grad():
        logp = actor.get_dist(td.copy()).log_prob(td["action"])
    return ((logp - td["action_log_prob"]).exp().unsqueeze(-1) * td["advantage"]).mean()


# -- conjugate gradient ------------------------------------------------------------------------------
def test_conjugate_gradient_solves_spd_system():
    g = torch.Generator().manual_seed(0)
    m = torch.randn(10, 10, generator=g, dtype=torch.float64)
    a = m @ m.T + torch.eye(10, dtype=torch.float64)
    b = torch.randn(10, generator=g, dtype=torch.float64)
    calls = []

    def fvp(v):
        calls.append(1)
        return a @ v

    x, residual = conjugate_gradient(fvp, b, iters=10, residual_tol=0.0)
    exact = torch.linalg.solve(a, b)
    assert len(calls) <= 10
    assert (x - exact).norm() / exact.norm() <= 1e-6
    assert residual <= 1e-6 * b.norm()
    zero, res0 = conjugate_gradient(fvp, torch.zeros(10, dtype=torch.float64), iters=5)
    assert torch.equal(zero, torch.zeros(10, dtype=torch.float64)) and res0 == 0
    with pytest.raises(ValueError, match="iters.*0"):
        conjugate_gradient(fvp, b, iters=0)


# -- Fisher-vector product against the explicit Hessian ---------------------------------------------
def _tiny_gaussian():
    """Linear 3 -> 2*2 + NormalParamExtractor, TanhNormal, in float64."""
    torch.manual_seed(3)
    net = nn.Sequential(nn.Linear(OBS, 2 * ACT), NormalParamExtractor()).double()
    actor = ProbabilisticActor(TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"]),
                               in_keys=["loc", "scale"], distribution_class=TanhNormal, return_log_prob=True)
    td = TensorDict({"observation": torch.randn(64, OBS, dtype=torch.float64)}, [64])
    with torch.no_grad():
        actor(td)
    td["advantage"] = torch.randn(64, 1, dtype=torch.float64)
    return actor, td


def _explicit_kl_hessian(loss, td):
    """Hessian of mean KL(stored || pi_theta) in the flat policy parameters, by autograd.functional."""
    names = [k[-1] for k, p in loss.actor_network_params.items(True, True) if p.requires_grad]
    assert names == ["weight", "bias"]
    flat0 = _flat_params(loss)
    obs, loc0, scale0 = td["observation"], td["loc"], td["scale"]
    extract = NormalParamExtractor()

    def mean_kl(flat):
        w = flat[:2 * ACT * OBS].view(2 * ACT, OBS)
        b = flat[2 * ACT * OBS:]
        loc, scale = extract(obs @ w.T + b)
        return _normal_kl(loc0, scale0, loc, scale)

    return torch.autograd.functional.hessian(mean_kl, flat0)


def test_fisher_vector_product_is_kl_hessian_times_vector():
    actor, td = _tiny_gaussian()
    loss = TRPOLoss(actor, None, cg_damping=0.1)
    hessian = _explicit_kl_hessian(loss, td)
    v = torch.randn(hessian.shape[0], dtype=torch.float64)
    assert torch.allclose(loss.fisher_vector_product(td, damping=0.0)(v), hessian @ v, atol=1e-5, rtol=0)
    assert torch.allclose(loss.fisher_vector_product(td)(v), hessian @ v + 0.1 * v, atol=1e-5, rtol=0)
    # without the stored loc / scale the reference is the current policy, detached: same Hessian
    bare = td.exclude("loc", "scale")
    assert torch.allclose(loss.fisher_vector_product(bare, damping=0.0)(v), hessian @ v, atol=1e-5, rtol=0)


def test_conjugate_gradient_with_fisher_vector_products():
    actor, td = _tiny_gaussian()
    loss = TRPOLoss(actor, None)
    damped = _explicit_kl_hessian(loss, td) + 0.1 * torch.eye(4 * OBS + 2 * ACT, dtype=torch.float64)
    g = torch.randn(damped.shape[0], dtype=torch.float64)
    x, _ = conjugate_gradient(loss.fisher_vector_product(td, damping=0.1), g, iters=damped.shape[0],
                              residual_tol=0.0)
    assert (damped @ x - g).norm() / g.norm() <= 1e-6


# -- the policy step ----------------------------------------------------------------------------------
def test_policy_step_stays_in_trust_region_and_improves():
    actor, critic = _project_nets()
    loss = TRPOLoss(actor, critic, max_kl=0.01, cg_iters=10)
    td = _batch(actor)
    before, surrogate_before = _flat_params(loss), _surrogate(actor, td)
    out = loss.policy_step(td)
    assert set(out) >= {"kl", "surrogate_improvement", "step_fraction", "cg_residual"}
    assert 0 < out["step_fraction"] <= 1 and out["surrogate_improvement"] > 0
    assert 0 < out["kl"] <= 0.01
    assert not torch.equal(_flat_params(loss), before)
    # the actor module shares the loss's parameters: recompute KL and surrogate with it
    with torch.no_grad():
        new = actor(td.select("observation").clone())
    kl = _normal_kl(td["loc"], td["scale"], new["loc"], new["scale"])
    assert kl <= 0.01 * (1 + 1e-4)
    assert kl == pytest.approx(out["kl"], rel=1e-4, abs=1e-7)
    surrogate_after = _surrogate(actor, td)
    assert surrogate_after > surrogate_before
    assert (surrogate_after - surrogate_before).item() == pytest.approx(out["surrogate_improvement"], rel=1e-3, abs=1e-6)
    # forward reports the same KL from the stored loc / scale
    assert loss(td)["kl_approx"].item() == pytest.approx(out["kl"], rel=1e-4, abs=1e-7)


def test_zero_advantage_leaves_parameters_untouched():
    actor, critic = _project_nets()
    loss = TRPOLoss(actor, critic)
    td = _batch(actor)
    td["advantage"] = torch.zeros(N, 1)
    before = _flat_params(loss)
    out = loss.policy_step(td)
    assert out["step_fraction"] == 0 and out["surrogate_improvement"] == 0
    assert torch.equal(_flat_params(loss), before)


def test_tiny_trust_region_changes_nothing_measurable():
    actor, critic = _project_nets()
    loss = TRPOLoss(actor, critic, max_kl=1e-12)
    td = _batch(actor)
    before = _flat_params(loss)
    out = loss.policy_step(td)
    after = _flat_params(loss)
    # exact TRPO still takes a step of KL ~ 1e-12 (here: accepted, parameters move by ~1e-6);
    # float32 rounding may instead reject it, which must then restore the parameters bit for bit
    if out["step_fraction"] == 0:
        assert torch.equal(after, before)
    else:
        assert out["kl"] <= 1e-12
        assert (after - before).abs().max() < 1e-5


def test_rejected_line_search_restores_parameters_exactly():
    # stale batch: the stored old policy is already far outside the trust region of the current
    # one, so no step size satisfies KL(old || new) <= max_kl
    actor, critic = _project_nets()
    loss = TRPOLoss(actor, critic, max_kl=0.01, max_backtracks=5)
    td = _batch(actor)
    td["loc"] = td["loc"] + 1.0
    before = _flat_params(loss)
    out = loss.policy_step(td)
    assert out["step_fraction"] == 0 and out["surrogate_improvement"] == 0
    assert out["kl"] > 0.01
    assert torch.equal(_flat_params(loss), before)


# -- forward: surrogate, KL estimate, critic ---------------------------------------------------------
def test_forward_surrogate_and_log_ratio_kl():
    actor, critic = _project_nets()
    loss = TRPOLoss(actor, critic)
    td = _batch(actor)
    with torch.no_grad():  # move the policy so that ratios and the KL are not trivial
        for p in loss.policy_parameters():
            p.add_(0.05 * torch.randn_like(p))
    out = loss(td)
    assert out["loss_objective"].item() == pytest.approx(-_surrogate(actor, td).item(), rel=1e-5, abs=1e-7)
    with torch.no_grad():
        new = actor(td.select("observation").clone())
        logp = actor.get_dist(td.copy()).log_prob(td["action"])
    analytic = _normal_kl(td["loc"], td["scale"], new["loc"], new["scale"])
    assert out["kl_approx"].item() == pytest.approx(analytic.item(), rel=1e-4)
    estimate = (td["action_log_prob"] - logp).mean()
    assert loss(td.exclude("loc", "scale"))["kl_approx"].item() == pytest.approx(estimate.item(), rel=1e-4, abs=1e-7)


@pytest.mark.parametrize("kind, fn", [("smooth_l1", F.smooth_l1_loss), ("l2", F.mse_loss), ("l1", F.l1_loss)])
def test_loss_critic_matches_hand_computation(kind, fn):
    actor, critic = _project_nets()
    loss = TRPOLoss(actor, critic, critic_coeff=0.5, loss_critic_type=kind)
    td = _batch(actor)
    td["value_target"] = 3 * td["value_target"]  # beyond smooth_l1's quadratic zone for many rows
    with torch.no_grad():
        value = critic(td.select("observation").clone())["state_value"]
    expected = 0.5 * fn(value, td["value_target"])
    assert loss.loss_critic(td).item() == pytest.approx(expected.item(), rel=1e-5)
    out = loss(td)
    assert out["loss_critic"].item() == pytest.approx(expected.item(), rel=1e-5)
    out["loss_critic"].backward()
    assert all(p.grad is None or p.grad.abs().max() == 0 for p in loss.policy_parameters())
    assert any(p.grad is not None and p.grad.abs().max() > 0 for p in loss.critic_network_params.values(True, True))


def test_missing_advantage_comes_from_the_value_estimator():
    actor, critic = _project_nets()
    torch.manual_seed(5)
    td = TensorDict({"observation": torch.randn(4, 16, OBS),
                     "next": {"observation": torch.randn(4, 16, OBS), "reward": torch.randn(4, 16, 1),
                              "done": torch.zeros(4, 16, 1, dtype=torch.bool),
                              "terminated": torch.zeros(4, 16, 1, dtype=torch.bool)}}, [4, 16])
    with torch.no_grad():
        actor(td)
    loss = TRPOLoss(actor, critic).make_value_estimator(gamma=0.9, lmbda=0.95)
    with_gae = td.clone()
    with torch.no_grad():
        GAE(gamma=0.9, lmbda=0.95, value_network=critic)(with_gae)
    assert "advantage" not in td.keys()
    assert loss(td)["loss_objective"].item() == pytest.approx(loss(with_gae)["loss_objective"].item(), rel=1e-5)


# -- bad input ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name, value", [("max_kl", 0.0), ("max_kl", -0.01), ("cg_iters", 0),
                                         ("backtrack_coeff", 0.0), ("backtrack_coeff", 1.0),
                                         ("backtrack_coeff", 1.5), ("max_backtracks", 0)])
def test_bad_hyperparameters_raise(name, value):
    actor, critic = _project_nets()
    with pytest.raises(ValueError, match=rf"{name}.*{re.escape(repr(value))}"):
        TRPOLoss(actor, critic, **{name: value})
