"""Behaviour cloning on demonstration rows (fsc_torchrl.objectives.behaviour_cloning): the exact
term on a hand-built batch, the Q-filter, the same loss and gradients on the lean and the vmap
path of TD3 and SD3, and a gradient that pulls the actor towards the demonstrated actions."""

import pytest
import torch

from fsc_torchrl.objectives import DEMONSTRATION_KEY, FastTD3Loss, SD3Loss, TwoStepSD3Loss
from fsc_torchrl.objectives.behaviour_cloning import bc_term

from test_fast_updates import HIGH, LOW, TOL, networks, rows

DEMOS = torch.tensor([True, False, True, True, False, True])


def _loss(kind, weight, fast=True, q_filter=True):
    actor, critic = networks("relu")
    options = dict(bounds=(LOW, HIGH), bc_weight=weight, bc_q_filter=q_filter, fast_path=fast)
    if kind == "td3":
        loss = FastTD3Loss(actor, critic, **options)
    elif kind == "sd3":
        loss = SD3Loss(actor, critic, num_samples=3, **options)
    else:
        loss = TwoStepSD3Loss(actor, critic, num_samples=3, **options)
    loss.make_value_estimator(gamma=0.9)
    return loss


def _rows(kind):
    batch = rows(levels=2 if kind == "two_step_sd3" else 1)
    batch.set(DEMONSTRATION_KEY, DEMOS.clone())
    return batch


def test_term_formula_filter_and_diagnostics():
    q = torch.tensor([1.0, -3.0, 2.0])
    action = torch.tensor([[0.0, 1.0], [1.0, 1.0], [0.5, 0.5]])
    demo = torch.tensor([[1.0, 1.0], [0.0, 0.0], [0.5, -0.5]])
    flags = torch.tensor([True, False, True])
    # lambda * mean|Q| * d * mean_a (pi - a)^2: 0.4 * 2 * [0.5, 0 (no demo), 0.5]
    term, d = bc_term(q, action, demo, flags, 0.4)
    assert torch.allclose(term, torch.tensor([0.4, 0.0, 0.4]))
    assert d["bc_fraction"] == pytest.approx(2 / 3) and d["bc_error"] == pytest.approx(0.5)
    # the Q-filter keeps the rows whose demonstrated action the critic rates above the actor's
    term, d = bc_term(q, action, demo, flags, 0.4, q_demo=torch.tensor([0.5, 9.0, 2.5]))
    assert torch.allclose(term, torch.tensor([0.0, 0.0, 0.4]))
    assert d["bc_fraction"] == pytest.approx(1 / 3) and d["bc_error"] == pytest.approx(0.5)  # over every demo row
    term, d = bc_term(q, action, demo, torch.zeros(3, dtype=torch.bool), 0.4)
    assert (term == 0).all() and d["bc_error"] == 0  # no demonstration in the batch


@pytest.mark.parametrize("kind", ["td3", "sd3", "two_step_sd3"])
@pytest.mark.parametrize("q_filter", [True, False])
def test_cloning_adds_exactly_its_term_on_both_paths(kind, q_filter):
    batch = _rows(kind)
    plain = _loss(kind, 0.0)
    fast, slow = _loss(kind, 0.7, q_filter=q_filter), _loss(kind, 0.7, fast=False, q_filter=q_filter)
    assert fast.fast_path_active and not slow.fast_path_active
    base, meta = plain.actor_loss(batch)
    q = meta["state_action_value_actor"]
    # each actor's action and its critic's value of the demonstrated action, by hand
    actors = [plain.actor_network_params] if kind == "td3" else [plain.actor_network_params[i] for i in range(2)]
    critics = plain.qvalue_network_params
    extra, fractions = 0.0, []
    for i, p in enumerate(actors):
        with p.to_module(plain.actor_network):
            pi = plain.actor_network(batch.select("observation").clone())["action"]
        with critics[i].to_module(plain.qvalue_network):
            q_demo = plain.qvalue_network(batch.select("observation", "action").clone())["state_action_value"].squeeze(-1)
        cloned = DEMOS & (q_demo > q[i]) if q_filter else DEMOS
        fractions.append(cloned.float().mean())
        extra = extra + 0.7 * q[i].abs().mean() * (cloned * (pi - batch["action"]).pow(2).mean(-1)).mean()
    if q_filter:
        assert 0 < sum(fractions) / len(fractions) < DEMOS.float().mean()  # the filter keeps some demo rows, not all
    grads = []
    for loss in (fast, slow):
        value, meta = loss.actor_loss(batch)
        assert value.item() == pytest.approx((base + extra).item(), rel=1e-5)
        assert meta["bc_fraction"].item() == pytest.approx((sum(fractions) / len(fractions)).item())
        grads.append(torch.autograd.grad(value, [p for p in loss.actor_network_params.values(True, True) if p.requires_grad]))
    for g_fast, g_slow in zip(*grads):
        torch.testing.assert_close(g_fast, g_slow, **TOL)


@pytest.mark.parametrize("kind", ["td3", "sd3"])
def test_descent_on_the_cloning_term_moves_the_actor_to_the_demonstrations(kind):
    batch = _rows(kind)
    loss = _loss(kind, 1000.0, q_filter=False)  # the cloning term dominates the Q term
    params = [p for p in loss.actor_network_params.values(True, True) if p.requires_grad]
    optimiser = torch.optim.Adam(params, lr=1e-2)

    def error():
        return loss.actor_loss(batch)[1]["bc_error"].item()

    before = error()
    for _ in range(50):
        optimiser.zero_grad()
        loss.actor_loss(batch)[0].backward()
        optimiser.step()
    assert error() < 0.5 * before


def test_bad_weights_are_refused():
    with pytest.raises(ValueError, match="bc_weight must be a number >= 0 .*got -0.1"):
        _loss("sd3", -0.1)
    with pytest.raises(ValueError, match="bc_weight must be a number >= 0 .*got 'x'"):
        _loss("td3", "x")


def test_rows_without_the_flag_are_refused_only_when_cloning():
    batch = rows(levels=1)
    _loss("sd3", 0.0).actor_loss(batch)  # off: the flag is not read
    for kind in ("sd3", "td3"):
        with pytest.raises(KeyError, match=f"demonstration flag '{DEMONSTRATION_KEY}', and these rows have none"):
            _loss(kind, 0.4).actor_loss(batch)
