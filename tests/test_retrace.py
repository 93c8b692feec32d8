"""Retrace(λ) targets (:func:`~fsc_torchrl.objectives.retrace.retrace_targets`) against hand
computations and their known limits, and :class:`~fsc_torchrl.objectives.retrace.SACRetraceLoss`
against a reference built from the same networks (the project's actor and critic builders).
"""

import copy
import math

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.objectives import SACLoss
from torchrl.objectives.sac import compute_rsample_log_prob

from fsc_torchrl.objectives.retrace import SACRetraceLoss, retrace_targets
from fsc_torchrl.training.networks import make_qvalue, make_stochastic_actor


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def t64(rows):
    return torch.tensor(rows, dtype=torch.float64)


# -- retrace_targets -----------------------------------------------------------------------------
def test_hand_computed_targets_with_termination_and_truncation():
    gamma, lmbda = 0.9, 0.8
    # row 0: terminated at t = 1 (t = 2 starts a new episode); row 1: truncated at t = 0
    r = [[1.0, 2.0, -1.0], [0.5, -0.5, 1.0]]
    v = [[0.5, 3.0, 1.5], [2.0, -1.0, 0.8]]
    q = [[0.2, 0.7, -0.4], [1.0, 0.3, 0.6]]
    ratio = [[0.5, 2.0, 0.25], [1.0, 0.5, 0.25]]  # π/μ of the stored actions
    log_mu = [[-1.0, -0.3, -2.0], [-0.7, -1.5, 0.2]]
    log_pi = [[m + math.log(x) for m, x in zip(ms, xs)] for ms, xs in zip(log_mu, ratio)]
    done = [[0, 1, 0], [1, 0, 0]]
    term = [[0, 1, 0], [0, 0, 0]]

    # row 0, backwards
    g02 = -1.0 + gamma * 1.5                                  # 0.35: the last step is one-step
    g01 = 2.0                                                 # terminated: no bootstrap, no trace
    c01 = lmbda * min(1.0, 2.0)                               # 0.8: the ratio 2 is truncated to 1
    g00 = 1.0 + gamma * 0.5 + gamma * c01 * (g01 - 0.7)       # 1.45 + 0.72 * 1.3 = 2.386
    # row 1, backwards
    g12 = 1.0 + gamma * 0.8                                   # 1.72
    c12 = lmbda * 0.25                                        # 0.2
    g11 = -0.5 + gamma * -1.0 + gamma * c12 * (g12 - 0.6)     # -1.4 + 0.18 * 1.12 = -1.1984
    g10 = 0.5 + gamma * 2.0                                   # truncated: bootstraps, trace cut: 2.3
    expected = t64([[g00, g01, g02], [g10, g11, g12]])
    assert expected.flatten().tolist() == pytest.approx([2.386, 2.0, 0.35, 2.3, -1.1984, 1.72])

    got = retrace_targets(t64(q), t64(v), t64(r), t64(log_pi), t64(log_mu), torch.tensor(done, dtype=torch.bool),
                          torch.tensor(term, dtype=torch.bool), gamma, lmbda)
    torch.testing.assert_close(got, expected, rtol=0, atol=1e-12)
    # 0/1 float flags work as bools do
    got_f = retrace_targets(t64(q), t64(v), t64(r), t64(log_pi), t64(log_mu), t64(done), t64(term), gamma, lmbda)
    torch.testing.assert_close(got_f, expected, rtol=0, atol=1e-12)


def random_sequences(B=3, T=6, seed=0, dones=True):
    g = torch.Generator().manual_seed(seed)
    x = {k: torch.randn(B, T, generator=g, dtype=torch.float64) for k in ("q", "v", "r", "log_pi", "log_mu")}
    done = torch.zeros(B, T, dtype=torch.bool)
    term = torch.zeros(B, T, dtype=torch.bool)
    if dones:
        done[0, 2] = term[0, 2] = True   # terminated mid-sequence
        done[1, 3] = True                # truncated mid-sequence
    return x, done, term


def test_lambda_zero_is_one_step_soft_td():
    x, done, term = random_sequences()
    got = retrace_targets(x["q"], x["v"], x["r"], x["log_pi"], x["log_mu"], done, term, 0.95, 0.0)
    torch.testing.assert_close(got, x["r"] + 0.95 * (~term).double() * x["v"], rtol=0, atol=1e-12)


def test_on_policy_lambda_one_is_corrected_n_step_sum():
    """π = μ, λ = 1, truncation 1, no dones: every c is 1 and
    G_t = Q(s_t, a_t) + Σ_{k≥t} γ^{k-t} δ_k with δ_k = r_k + γ V(s_{k+1}) - Q(s_k, a_k)."""
    x, done, term = random_sequences(dones=False)
    gamma, T = 0.9, x["q"].shape[-1]
    got = retrace_targets(x["q"], x["v"], x["r"], x["log_mu"], x["log_mu"], done, term, gamma, 1.0)
    delta = x["r"] + gamma * x["v"] - x["q"]
    expected = torch.stack([x["q"][:, t] + sum(gamma ** (k - t) * delta[:, k] for k in range(t, T))
                            for t in range(T)], dim=-1)
    torch.testing.assert_close(got, expected, rtol=0, atol=1e-10)
    # with a consistent critic (V(s_{k+1}) == Q(s_{k+1}, a_{k+1})) this is the plain n-step return
    v = torch.cat([x["q"][:, 1:], x["v"][:, -1:]], dim=-1)
    got = retrace_targets(x["q"], v, x["r"], x["log_mu"], x["log_mu"], done, term, gamma, 1.0)
    n_step = torch.stack([sum(gamma ** (k - t) * x["r"][:, k] for k in range(t, T)) + gamma ** (T - t) * v[:, -1]
                          for t in range(T)], dim=-1)
    torch.testing.assert_close(got, n_step, rtol=0, atol=1e-10)


def test_tiny_ratios_tend_to_one_step_target():
    x, done, term = random_sequences()
    one_step = x["r"] + 0.9 * (~term).double() * x["v"]
    far = retrace_targets(x["q"], x["v"], x["r"], x["log_mu"] - 40.0, x["log_mu"], done, term, 0.9, 1.0)
    near = retrace_targets(x["q"], x["v"], x["r"], x["log_mu"] - 2.0, x["log_mu"], done, term, 0.9, 1.0)
    torch.testing.assert_close(far, one_step, rtol=0, atol=1e-12)
    assert (near - one_step)[:, :-1].abs().max() > 1e-3  # the trace is still felt at ratio e^-2


def test_truncation_bounds_large_ratios_and_shapes_are_checked():
    x, done, term = random_sequences()
    args = (x["q"], x["v"], x["r"])
    # ratios e^30 without overflow: truncated to 1 they equal π = μ
    big = retrace_targets(*args, x["log_mu"] + 30.0, x["log_mu"], done, term, 0.9, 0.7)
    same = retrace_targets(*args, x["log_mu"], x["log_mu"], done, term, 0.9, 0.7)
    torch.testing.assert_close(big, same, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="log_mu"):
        retrace_targets(*args, x["log_pi"], x["log_mu"][:, :-1], done, term, 0.9, 0.7)


# -- SACRetraceLoss --------------------------------------------------------------------------------
B, T, OBS, ACT = 4, 5, 3, 2
GAMMA, LMBDA, ALPHA = 0.95, 0.9, 0.5
NET = OmegaConf.create({"hidden": [16, 16], "activation": "tanh"})
SPEC = Bounded(low=-1.0, high=1.0, shape=(ACT,))


def make_loss(cls=SACRetraceLoss, **kwargs):
    torch.manual_seed(0)
    actor = make_stochastic_actor(OBS, SPEC, NET)
    critic = make_qvalue(OBS, SPEC, NET)
    ref_critic = copy.deepcopy(critic)
    extra = dict(lmbda=LMBDA) if cls is SACRetraceLoss and "lmbda" not in kwargs else {}
    loss = cls(actor, critic, num_qvalue_nets=2, loss_function="l2", alpha_init=ALPHA, **extra, **kwargs)
    loss.make_value_estimator(gamma=GAMMA)
    with torch.no_grad():  # target critics unlike the online ones, as after some updates
        for p in loss.target_qvalue_network_params.values(True, True):
            p.add_(0.1 * torch.randn_like(p))
    return loss, actor, ref_critic


def sequence_batch(actor):
    g = torch.Generator().manual_seed(1)
    states = torch.randn(B, T + 1, OBS, generator=g)
    obs, next_obs = states[:, :-1].clone(), states[:, 1:].clone()
    done = torch.zeros(B, T, 1, dtype=torch.bool)
    term = torch.zeros(B, T, 1, dtype=torch.bool)
    done[1, 2] = term[1, 2] = True  # row 1 terminates at t = 2,
    done[2, 1] = True               # row 2 is truncated at t = 1,
    done[3, T - 1] = True           # row 3 at its last step
    for b, t in ((1, 2), (2, 1)):   # after a done step the next row starts from a reset state
        obs[b, t + 1] = torch.randn(OBS, generator=g)
    action = torch.rand(B, T, ACT, generator=g) * 1.8 - 0.9
    td = TensorDict({"observation": obs, "action": action,
                     "next": {"observation": next_obs, "reward": torch.randn(B, T, 1, generator=g),
                              "done": done, "terminated": term}}, batch_size=[B, T])
    with torch.no_grad():  # μ near the current π: some ratios above 1 (truncated), some below
        log_pi = actor.get_dist(td.select("observation")).log_prob(action)
    td["behaviour_log_prob"] = log_pi + 0.5 * torch.randn(B, T, generator=g)
    return td


def twin_q(critic, params, td):
    """[2, B, T]: each twin's Q at the rows' observation and action, through the plain module."""
    outs = []
    for j in range(2):
        p = dict(params[j].flatten_keys(".").items())
        out = torch.func.functional_call(critic, p, (td.select("observation", "action").clone(),))
        outs.append(out["state_action_value"].squeeze(-1))
    return torch.stack(outs)


def reference_targets(loss, actor, critic, td, seed):
    """The Retrace targets by hand from the same networks, with the loss's draw of a' ~ π."""
    with torch.no_grad():
        torch.manual_seed(seed)
        next_td = td["next"].select("observation").clone()
        next_action, next_log_prob = compute_rsample_log_prob(actor.get_dist(next_td))
        next_td["action"] = next_action
        v_next = twin_q(critic, loss.target_qvalue_network_params, next_td).min(0)[0] - ALPHA * next_log_prob
        q_taken = twin_q(critic, loss.target_qvalue_network_params, td).min(0)[0]
        log_pi = actor.get_dist(td.select("observation").clone()).log_prob(td["action"])
        return retrace_targets(q_taken, v_next, td["next", "reward"].squeeze(-1), log_pi, td["behaviour_log_prob"],
                               td["next", "done"].squeeze(-1), td["next", "terminated"].squeeze(-1), GAMMA, LMBDA)


def test_loss_qvalue_is_mse_to_hand_retrace_targets_and_trains_the_critics():
    loss, actor, critic = make_loss()
    td = sequence_batch(actor)
    torch.manual_seed(3)
    out = loss(td.clone())
    for k in ("loss_actor", "loss_qvalue", "loss_alpha"):
        assert out[k].shape == () and torch.isfinite(out[k]), k
    assert out["alpha"].item() == pytest.approx(ALPHA)

    targets = reference_targets(loss, actor, critic, td, seed=3)
    # the trace matters here: the targets are not the one-step ones
    loss0, _, _ = make_loss(lmbda=0.0)
    torch.manual_seed(3)
    assert (loss0._compute_target_v2(td.clone()) - targets).abs().max() > 1e-3
    q = twin_q(critic, loss.qvalue_network_params.detach(), td)
    expected = ((q - targets) ** 2).sum(0).mean()   # each twin to the same target, as SACLoss
    torch.testing.assert_close(out["loss_qvalue"], expected, rtol=1e-5, atol=1e-6)

    out["loss_qvalue"].backward()
    grads = [p.grad for p in loss.qvalue_network_params.values(True, True)]
    assert all(g is not None and torch.isfinite(g).all() for g in grads) and any(g.abs().sum() > 0 for g in grads)
    # the target is built under no_grad: nothing reaches the actor or the target critics
    assert all(p.grad is None for p in loss.actor_network_params.values(True, True))
    assert all(not p.requires_grad for p in loss.target_qvalue_network_params.values(True, True))


def test_lambda_zero_matches_torchrl_sacloss():
    """With λ = 0 the Retrace target is SAC's one-step target: all losses equal SACLoss's."""
    retrace, actor, _ = make_loss(lmbda=0.0)
    sac, _, _ = make_loss(SACLoss)
    sac.load_state_dict(retrace.state_dict())
    td = sequence_batch(actor)
    torch.manual_seed(5)
    got = retrace(td.clone())
    torch.manual_seed(5)
    want = sac(td.clone())
    for k in ("loss_actor", "loss_qvalue", "loss_alpha", "entropy"):
        torch.testing.assert_close(got[k], want[k], rtol=1e-5, atol=1e-6, msg=k)


def test_reduction_none_keeps_the_sequence_shape():
    loss, actor, _ = make_loss(reduction="none", scalar_output_mode="exclude")
    out = loss(sequence_batch(actor))
    for k in ("loss_actor", "loss_qvalue", "loss_alpha"):
        assert out[k].shape == (B, T), k


def test_missing_behaviour_log_prob_is_a_clear_error():
    loss, actor, _ = make_loss()
    assert "behaviour_log_prob" in loss.in_keys
    td = sequence_batch(actor)
    with pytest.raises(ValueError, match="behaviour_log_prob.*Retrace needs the behaviour policy's log-prob"):
        loss(td.exclude("behaviour_log_prob"))
    loss.set_keys(behaviour_log_prob="mu_log_prob")
    with pytest.raises(ValueError, match="mu_log_prob"):
        loss(td)
    td["mu_log_prob"] = td["behaviour_log_prob"]
    assert torch.isfinite(loss(td)["loss_qvalue"])
