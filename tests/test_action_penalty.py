"""The pre-tanh action penalty of the deterministic actors: its exact value on a hand-built
batch, the same loss and gradients on the lean and the vmap path, and the restoring gradient it
gives a saturated actor (where the plain actor loss gives none)."""

import pytest
import torch
from tensordict import TensorDict

from fsc_torchrl.objectives import FastTD3Loss, SD3Loss
from fsc_torchrl.objectives.action_penalty import SATURATED_PRETANH, diagnostics, penalty, pretanh_from_action

from test_fast_updates import ACT, HIGH, LOW, OBS, TOL, networks, rows


def _loss(kind, coefficient, fast=True, limit=0.0):
    actor, critic = networks("relu")
    options = dict(bounds=(LOW, HIGH), pretanh_penalty=coefficient, pretanh_limit=limit, fast_path=fast)
    if kind == "td3":
        loss = FastTD3Loss(actor, critic, **options)
    else:
        loss = SD3Loss(actor, critic, num_samples=3, **options)
    loss.make_value_estimator(gamma=0.9)
    return loss


def test_penalty_formula_and_diagnostics():
    q = torch.tensor([1.0, -3.0])
    u = torch.tensor([[1.0, 2.0], [0.0, 4.0]])
    # lambda * mean|Q| * mean_d(u^2): 0.1 * 2 * [2.5, 8]
    assert torch.allclose(penalty(q, u, 0.1), torch.tensor([0.5, 1.6]))
    # with a free range |u| <= 1.5: only the excess counts, 0.1 * 2 * [0.25 / 2, 6.25 / 2]
    assert torch.allclose(penalty(q, u, 0.1, limit=1.5), torch.tensor([0.025, 0.625]))
    d = diagnostics(u)
    assert d["pretanh_abs"] == pytest.approx(7 / 4) and d["saturated_fraction"] == pytest.approx(0.25)  # only |4| > 2.65
    a = LOW + (torch.tanh(torch.tensor([0.3, -1.2])) + 1) / 2 * (HIGH - LOW)
    assert torch.allclose(pretanh_from_action(a, torch.tensor(LOW), torch.tensor(HIGH)), torch.tensor([0.3, -1.2]), atol=1e-5)
    assert SATURATED_PRETANH == pytest.approx(2.6467, abs=1e-4)


@pytest.mark.parametrize("kind", ["td3", "sd3"])
def test_penalty_adds_exactly_its_term_on_both_paths(kind):
    batch = rows(levels=1)
    plain = _loss(kind, 0.0)
    fast, slow = _loss(kind, 0.5), _loss(kind, 0.5, fast=False)
    assert fast.fast_path_active and not slow.fast_path_active
    base, meta = plain.actor_loss(batch)
    q = meta["state_action_value_actor"]
    # the actors' pre-tanh outputs, by hand
    params = plain.actor_network_params
    twins = [params] if kind == "td3" else [params[i] for i in range(2)]
    extra = 0.0
    for i, p in enumerate(twins):
        with p.to_module(plain.actor_network):
            u = plain.actor_network.module[0](batch["observation"])
        extra = extra + 0.5 * q[i].abs().mean() * u.pow(2).mean()
    grads = []
    for loss in (fast, slow):
        value, meta = loss.actor_loss(batch)
        assert value.item() == pytest.approx((base + extra).item(), rel=1e-5)
        assert 0 < meta["pretanh_abs"] < SATURATED_PRETANH
        grads.append(torch.autograd.grad(value, [p for p in loss.actor_network_params.values(True, True) if p.requires_grad]))
    for g_fast, g_slow in zip(*grads):
        torch.testing.assert_close(g_fast, g_slow, **TOL)


@pytest.mark.parametrize("kind", ["td3", "sd3"])
def test_a_saturated_actor_is_pulled_back_only_with_the_penalty(kind):
    batch = rows(levels=1)
    out_bias = {}
    for coefficient, limit in ((0.0, 0.0), (0.01, 0.0), (0.1, SATURATED_PRETANH)):
        loss = _loss(kind, coefficient, limit=limit)
        bias = dict(loss.actor_network_params.items(True, True))[("module", "0", "4", "bias")]  # last Linear
        with torch.no_grad():
            bias.fill_(12.0)  # tanh(12) is 1 in float32: every action on the box's upper edge
        value, meta = loss.actor_loss(batch)
        assert meta["saturated_fraction"] == 1.0
        (grad,) = torch.autograd.grad(value, [bias])
        out_bias[coefficient] = grad
    assert out_bias[0.0].abs().max() == 0  # the plain loss: no gradient at all
    assert (out_bias[0.01] > 0).all() and (out_bias[0.1] > 0).all()  # descent lowers the bias, back into the box


def test_actions_inside_the_free_range_cost_nothing():
    batch = rows(levels=1)
    free, plain = _loss("sd3", 0.1, limit=50.0), _loss("sd3", 0.0)
    assert free.actor_loss(batch)[0].item() == pytest.approx(plain.actor_loss(batch)[0].item(), rel=1e-6)
