"""SD3Loss / TwoStepSD3Loss targets against hand-computed values on tiny known networks.

Actors are linear (``a = W s + b``) and critics quadratic in the action
(``Q(s, a) = u·s + v a + w a² + c``), both with fixed weights, so every target can be written
below in plain torch. The loss's target noise is replaced by a known tensor
(``loss._draw_target_noise``), of shape ``[2 (twin), K, M, A]`` with ``M`` the flattened states
(for multi-step rows: level-major, ``index = (k - 1) * B + b``).
"""

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn

from torchrl.data import Bounded
from torchrl.modules import ValueOperator
from torchrl.objectives import SoftUpdate, TD3Loss

from fsc_torchrl.data import NStepTransitionBuilder
from fsc_torchrl.objectives import SD3Loss, TwinActorPolicy, TwoStepSD3Loss

OBS_DIM, ACT_DIM = 2, 1
GAMMA = 0.9
SIGMA, CLIP = 0.2, 0.5
LOW, HIGH = -1.0, 1.0
ACTOR_WEIGHTS = [([[0.5, -0.25]], [0.1]), ([[-0.3, 0.2]], [-0.05])]
CRITIC_WEIGHTS = [([1.0, -0.5], 0.8, -1.2, 0.3), ([0.7, 0.2], -0.4, -0.9, 0.1)]


class QuadraticCritic(nn.Module):
    def __init__(self, u, v, w, c):
        super().__init__()
        self.u = nn.Parameter(torch.tensor(u))
        self.v = nn.Parameter(torch.tensor(v))
        self.w = nn.Parameter(torch.tensor(w))
        self.c = nn.Parameter(torch.tensor(c))

    def forward(self, observation, action):
        return (observation * self.u).sum(-1, keepdim=True) + self.v * action + self.w * action**2 + self.c


def make_actor(i):
    lin = nn.Linear(OBS_DIM, ACT_DIM)
    with torch.no_grad():
        lin.weight.copy_(torch.tensor(ACTOR_WEIGHTS[i][0]))
        lin.bias.copy_(torch.tensor(ACTOR_WEIGHTS[i][1]))
    return TensorDictModule(lin, in_keys=["observation"], out_keys=["action"])


def make_critic(j):
    return ValueOperator(QuadraticCritic(*CRITIC_WEIGHTS[j]), in_keys=["observation", "action"])


# -- plain-torch reference ---------------------------------------------------------------------
def actor_ref(i, s):
    w, b = ACTOR_WEIGHTS[i]
    return s @ torch.tensor(w).T + torch.tensor(b)


def critic_ref(j, s, a):
    u, v, w, c = CRITIC_WEIGHTS[j]
    return (s * torch.tensor(u)).sum(-1) + v * a[..., 0] + w * a[..., 0] ** 2 + c


def sampled_q_min(i, s, noise_i):
    """``[K, M]``: min_j Q_j(s, clip(π_i(s) + clip(ε))) for noise ``[K, M, A]``."""
    a = (actor_ref(i, s) + noise_i.clamp(-CLIP, CLIP)).clamp(LOW, HIGH)
    return torch.minimum(critic_ref(0, s, a), critic_ref(1, s, a))


def soft_q_ref(i, s, noise_i, beta, importance_sampling=False):
    q = sampled_q_min(i, s, noise_i)
    if math.isinf(beta):
        return q.max(0).values
    weight = torch.exp(beta * (q - q.max(0).values))
    if importance_sampling:
        density = torch.exp(-(noise_i**2) / (2 * SIGMA**2)) / (SIGMA * math.sqrt(2 * math.pi))
        weight = weight / density.prod(-1)
    return (weight * q).sum(0) / weight.sum(0)


# -- helpers -----------------------------------------------------------------------------------
def flags(values):
    return torch.tensor(values, dtype=torch.bool).reshape(-1, 1)


def make_rows(batch=4, seed=0, terminated=None, truncated=None, valid2=None, terminated2=None,
              truncated2=None, levels=2):
    """Hand-built multi-step rows (``levels`` levels, random states/rewards, given flags)."""
    g = torch.Generator().manual_seed(seed)
    rand = lambda *shape: torch.randn(*shape, generator=g)
    zeros = [False] * batch
    term = [terminated or zeros, terminated2 or zeros] + [zeros] * (levels - 2)
    trunc = [truncated or zeros, truncated2 or zeros] + [zeros] * (levels - 2)
    valid = [[True] * batch, valid2 or [True] * batch] + [[True] * batch] * (levels - 2)
    block = None
    for k in range(levels, 0, -1):
        level = TensorDict(
            {
                "observation": rand(batch, OBS_DIM),
                "reward": rand(batch, 1),
                "terminated": flags(term[k - 1]),
                "truncated": flags(trunc[k - 1]),
                "done": flags(term[k - 1]) | flags(trunc[k - 1]),
                "transition_valid": flags(valid[k - 1]),
            },
            [batch],
        )
        if block is not None:
            level["action"] = rand(batch, ACT_DIM).clamp(LOW, HIGH)
            level["next"] = block
        block = level
    return TensorDict({"observation": rand(batch, OBS_DIM), "action": rand(batch, ACT_DIM).clamp(LOW, HIGH),
                       "next": block}, [batch])


def make_loss(cls=SD3Loss, **kwargs):
    kwargs = {"num_samples": 5, "policy_noise": SIGMA, "noise_clip": CLIP, **kwargs}
    loss = cls([make_actor(0), make_actor(1)], [make_critic(0), make_critic(1)], bounds=(LOW, HIGH), **kwargs)
    loss.make_value_estimator(gamma=GAMMA)
    SoftUpdate(loss, tau=0.005)  # registers target updates (silences TorchRL's warning)
    return loss


def inject_noise(loss, noise):
    def draw(shape, like):
        assert tuple(shape) == tuple(noise.shape), (shape, noise.shape)
        return noise.to(like.dtype)
    loss._draw_target_noise = draw


def make_noise(num_samples, num_states, seed=1):
    # scale 2σ so that some draws exceed the clip and the clipped/unclipped distinction matters
    return 2 * SIGMA * torch.randn(2, num_samples, num_states, ACT_DIM, generator=torch.Generator().manual_seed(seed))


def one_step_ref(rows, i, noise_i, beta, **kw):
    nxt = rows["next"]
    v = soft_q_ref(i, nxt["observation"], noise_i, beta, **kw)
    return nxt["reward"][:, 0] + GAMMA * (~nxt["terminated"][:, 0]).float() * v


# -- SD3 ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("beta, reduce", [
    (0.0, lambda q: q.mean(0)), (1e-9, lambda q: q.mean(0)),  # beta -> 0: the mean over samples
    (math.inf, lambda q: q.max(0).values), (1e6, lambda q: q.max(0).values),  # beta -> inf: the max
], ids=["beta0-mean", "beta1e-9-mean", "betainf-max", "beta1e6-max"])
def test_beta_limits_give_mean_and_max_over_samples(beta, reduce):
    rows = make_rows()
    loss = make_loss(beta=beta, num_samples=7)
    noise = make_noise(7, 4)
    inject_noise(loss, noise)
    target = loss.target_value(rows)
    for i in range(2):
        q = sampled_q_min(i, rows["next", "observation"], noise[i])
        torch.testing.assert_close(target[i], rows["next", "reward"][:, 0] + GAMMA * reduce(q))


@pytest.mark.parametrize("importance_sampling", [False, True])
def test_finite_beta_softmax_matches_formula(importance_sampling):
    rows = make_rows(seed=3)
    loss = make_loss(beta=3.0, num_samples=6, importance_sampling=importance_sampling)
    noise = make_noise(6, 4, seed=4)
    inject_noise(loss, noise)
    target = loss.target_value(rows)
    for i in range(2):
        expected = one_step_ref(rows, i, noise[i], 3.0, importance_sampling=importance_sampling)
        torch.testing.assert_close(target[i], expected)
    if importance_sampling:  # the weights really change the value (unclipped density used)
        plain = torch.stack([one_step_ref(rows, i, noise[i], 3.0) for i in range(2)])
        assert not torch.allclose(target, plain)


def test_each_critic_uses_its_own_target_actor():
    rows = make_rows(seed=5)
    loss = make_loss(beta=2.0, num_samples=4)
    noise = make_noise(4, 4, seed=6)
    inject_noise(loss, noise)
    target = loss.target_value(rows)
    swapped = [one_step_ref(rows, 1 - i, noise[i], 2.0) for i in range(2)]
    for i in range(2):
        torch.testing.assert_close(target[i], one_step_ref(rows, i, noise[i], 2.0))
        assert not torch.allclose(target[i], swapped[i])


def test_k1_reduces_to_td3_clipped_double_q_with_per_critic_actors():
    rows = make_rows(batch=5, seed=7, terminated=[False, True, False, False, False])
    loss = make_loss(beta=10.0, num_samples=1)
    seed = 11
    torch.manual_seed(seed)
    td3_noise = (torch.randn(5, ACT_DIM) * SIGMA)  # what TD3Loss draws (before clipping)
    inject_noise(loss, torch.stack([td3_noise, td3_noise]).unsqueeze(1))
    target = loss.target_value(rows)
    for i in range(2):
        td3 = TD3Loss(make_actor(i), [make_critic(0), make_critic(1)], bounds=(LOW, HIGH),
                      policy_noise=SIGMA, noise_clip=CLIP, loss_function="l2")
        td3.make_value_estimator(gamma=GAMMA)
        SoftUpdate(td3, tau=0.005)
        torch.manual_seed(seed)
        _, meta = td3.value_loss(rows.clone())
        torch.testing.assert_close(target[i], meta["target_value"])
        # and the plain TD3 formula
        expected = one_step_ref(rows, i, td3_noise.unsqueeze(0), 10.0)
        torch.testing.assert_close(target[i], expected)


def test_termination_stops_bootstrap_truncation_does_not():
    rows = make_rows(terminated=[True, False, False, False], truncated=[False, True, False, False])
    loss = make_loss(beta=1.0)
    noise = make_noise(5, 4)
    inject_noise(loss, noise)
    target = loss.target_value(rows)
    r = rows["next", "reward"][:, 0]
    torch.testing.assert_close(target[:, 0], r[0].expand(2))  # terminated: y = r
    for i in range(2):
        v = soft_q_ref(i, rows["next", "observation"], noise[i], 1.0)
        torch.testing.assert_close(target[i, 1], r[1] + GAMMA * v[1])  # truncated: bootstrap


def test_value_loss_is_sum_of_twin_mse_and_grads_only_critics():
    rows = make_rows(seed=8)
    loss = make_loss(beta=2.0, num_samples=3)
    noise = make_noise(3, 4, seed=9)
    inject_noise(loss, noise)
    value_loss, meta = loss.value_loss(rows)
    s, a = rows["observation"], rows["action"]
    expected = sum((critic_ref(i, s, a) - one_step_ref(rows, i, noise[i], 2.0)) ** 2 for i in range(2)).mean()
    torch.testing.assert_close(value_loss, expected)
    value_loss.backward()
    for p in loss.actor_network_params.values(True, True):
        assert p.grad is None
    grads = [p.grad for p in loss.qvalue_network_params.values(True, True)]
    assert all(g is not None for g in grads) and any(g.abs().sum() > 0 for g in grads)
    # each twin slice of every critic parameter gets a gradient (both critics are trained)
    assert all((g.reshape(2, -1).abs().sum(1) > 0).all() for g in grads if g.abs().sum() > 0)


def test_actor_loss_each_actor_ascends_own_critic_and_grads_only_actors():
    rows = make_rows(seed=10)
    loss = make_loss()
    actor_loss, _ = loss.actor_loss(rows)
    s = rows["observation"]
    expected = -sum(critic_ref(i, s, actor_ref(i, s)) for i in range(2)).mean()
    torch.testing.assert_close(actor_loss, expected)
    actor_loss.backward()
    for p in loss.qvalue_network_params.values(True, True):
        assert p.grad is None
    for p in loss.actor_network_params.values(True, True):
        assert p.grad is not None and (p.grad.reshape(2, -1).abs().sum(1) > 0).all()


def test_forward_returns_both_losses_and_writes_priority():
    rows = make_rows()
    loss = make_loss()
    out = loss(rows)
    assert {"loss_actor", "loss_qvalue", "target_value", "next_state_value"} <= set(out.keys())
    assert rows["td_error"].shape == (4,)


def test_soft_update_moves_targets_towards_sources():
    loss = make_loss()
    tau = 0.1
    updater = SoftUpdate(loss, tau=tau)
    old_target = loss.target_actor_network_params.clone()
    old_q_target = loss.target_qvalue_network_params.clone()
    with torch.no_grad():
        for p in list(loss.actor_network_params.values(True, True)) + list(loss.qvalue_network_params.values(True, True)):
            p.add_(1.0)
    updater.step()
    for key, target in loss.target_actor_network_params.items(True, True):
        expected = (1 - tau) * old_target[key] + tau * loss.actor_network_params[key]
        torch.testing.assert_close(target, expected)
    for key, target in loss.target_qvalue_network_params.items(True, True):
        expected = (1 - tau) * old_q_target[key] + tau * loss.qvalue_network_params[key]
        torch.testing.assert_close(target, expected)


def test_set_keys_renames_reward_and_flags():
    rows = make_rows(seed=12)
    rows["next", "reward_guide"] = rows["next", "reward"] + 5.0
    rows["next", "term_guide"] = flags([True, False, False, False])
    loss = make_loss(beta=1.0)
    noise = make_noise(5, 4)
    inject_noise(loss, noise)
    before = loss.target_value(rows)
    loss.set_keys(reward="reward_guide", terminated="term_guide")
    assert ("next", "reward_guide") in loss.in_keys
    after = loss.target_value(rows)
    torch.testing.assert_close(after[:, 1:], before[:, 1:] + 5.0)
    torch.testing.assert_close(after[:, 0], rows["next", "reward_guide"][0, 0].expand(2))
    with pytest.raises(ValueError, match="not an accepted"):
        loss.set_keys(rewardz="x")


def test_twin_actor_policy_picks_action_its_critic_prefers():
    loss = make_loss()
    s = torch.randn(16, OBS_DIM, generator=torch.Generator().manual_seed(13))
    td = TwinActorPolicy(loss)(TensorDict({"observation": s}, [16]))
    q = torch.stack([critic_ref(i, s, actor_ref(i, s)) for i in range(2)])
    best = q.argmax(0)
    expected = torch.where((best == 0).unsqueeze(-1), actor_ref(0, s), actor_ref(1, s))
    torch.testing.assert_close(td["action"], expected)
    assert (best == 0).any() and (best == 1).any()  # both branches exercised


def test_single_module_is_duplicated_into_twins():
    loss = SD3Loss(make_actor(0), make_critic(0), action_spec=Bounded(LOW, HIGH, (ACT_DIM,)))
    w = loss.actor_network_params["module", "weight"]
    assert w.shape == (2, ACT_DIM, OBS_DIM)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(num_samples=0), "num_samples"),
        (dict(beta=-1.0), "beta"),
        (dict(beta=float("nan")), "beta"),
        (dict(policy_noise=-0.1), "policy_noise"),
        (dict(noise_clip=-1.0), "noise_clip"),
        (dict(policy_noise=0.0, importance_sampling=True), "importance_sampling"),
        (dict(loss_function="huber"), "loss_function"),
    ],
)
def test_bad_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_loss(**kwargs)


def test_bad_twin_lists_and_bounds_raise():
    with pytest.raises(ValueError, match="list of 2"):
        SD3Loss([make_actor(0)] * 3, make_critic(0), bounds=(LOW, HIGH))
    with pytest.raises(ValueError, match="bounds"):
        SD3Loss(make_actor(0), make_critic(0))


# -- two-step / n-step -------------------------------------------------------------------------
def two_step_ref(rows, i, noise, beta, operator="max"):
    """The docstring formula: y = r + γ(1-d)·max(V(s'), r' + γ(1-d')V(s'')), one-step fallback."""
    batch = rows.shape[0]
    l1, l2 = rows["next"], rows["next", "next"]
    v1 = soft_q_ref(i, l1["observation"], noise[i][:, :batch], beta)
    v2 = soft_q_ref(i, l2["observation"], noise[i][:, batch:], beta)
    d1, d2 = (x["terminated"][:, 0].float() for x in (l1, l2))
    two = l2["reward"][:, 0] + GAMMA * (1 - d2) * v2
    inner = torch.maximum(v1, two) if operator == "max" else two
    cont = l2["transition_valid"][:, 0] & ~l1["done"][:, 0]
    inner = torch.where(cont, inner, v1)
    return l1["reward"][:, 0] + GAMMA * (1 - d1) * inner


@pytest.mark.parametrize("operator", ["max", "nstep"])
def test_two_step_target_matches_formula_in_all_episode_end_cases(operator):
    # rows: 0 plain, 1 terminated at s', 2 truncated at s', 3 s'' missing,
    #       4 terminated at s'', 5 truncated at s''
    batch = 6
    rows = make_rows(
        batch=batch, seed=20,
        terminated=[False, True, False, False, False, False],
        truncated=[False, False, True, False, False, False],
        valid2=[True, False, False, False, True, True],
        terminated2=[False, False, False, False, True, False],
        truncated2=[False, False, False, False, False, True],
    )
    beta = 2.0
    loss = make_loss(TwoStepSD3Loss, beta=beta, num_samples=4, operator=operator)
    noise = make_noise(4, 2 * batch, seed=21)
    inject_noise(loss, noise)
    target = loss.target_value(rows)
    r1, r2 = rows["next", "reward"][:, 0], rows["next", "next", "reward"][:, 0]
    for i in range(2):
        expected = two_step_ref(rows, i, noise, beta, operator)
        torch.testing.assert_close(target[i], expected)
        v1 = soft_q_ref(i, rows["next", "observation"], noise[i][:, :batch], beta)
        v2 = soft_q_ref(i, rows["next", "next", "observation"], noise[i][:, batch:], beta)
        # the cases spelled out
        torch.testing.assert_close(target[i, 1], r1[1])                                   # term at s'
        torch.testing.assert_close(target[i, 2], r1[2] + GAMMA * v1[2])                   # trunc at s'
        torch.testing.assert_close(target[i, 3], r1[3] + GAMMA * v1[3])                   # no s''
        longer4, longer5 = r2[4], r2[5] + GAMMA * v2[5]
        if operator == "max":
            longer4, longer5 = torch.maximum(v1[4], longer4), torch.maximum(v1[5], longer5)
        torch.testing.assert_close(target[i, 4], r1[4] + GAMMA * longer4)                 # term at s''
        torch.testing.assert_close(target[i, 5], r1[5] + GAMMA * longer5)                 # trunc at s''


def test_two_step_max_is_at_least_one_step_and_uses_own_actor_at_s2():
    rows = make_rows(batch=8, seed=22)
    loss = make_loss(TwoStepSD3Loss, beta=1.0, num_samples=3)
    noise = make_noise(3, 16, seed=23)
    inject_noise(loss, noise)
    target = loss.target_value(rows)
    one = torch.stack([one_step_ref(rows, i, noise[i][:, :8], 1.0) for i in range(2)])
    assert (target >= one - 1e-6).all() and (target > one + 1e-6).any()
    # the authors' bug (actor 1 at s'' for both critics) would give another target for critic 2
    l2 = rows["next", "next"]
    buggy_v2 = soft_q_ref(0, l2["observation"], noise[1][:, 8:], 1.0)
    v1 = soft_q_ref(1, rows["next", "observation"], noise[1][:, :8], 1.0)
    buggy = rows["next", "reward"][:, 0] + GAMMA * torch.maximum(v1, l2["reward"][:, 0] + GAMMA * buggy_v2)
    assert not torch.allclose(target[1], buggy)


def test_three_step_target_is_max_over_horizons():
    batch = 5
    rows = make_rows(batch=batch, seed=24, levels=3)
    rows["next", "next", "next", "transition_valid"] = flags([True, True, False, True, True])
    rows["next", "next", "next", "terminated"] = flags([False, False, False, True, False])
    rows["next", "next", "next", "done"] = rows["next", "next", "next", "terminated"].clone()
    beta = 1.5
    loss = make_loss(TwoStepSD3Loss, beta=beta, num_samples=4, num_steps=3)
    noise = make_noise(4, 3 * batch, seed=25)
    inject_noise(loss, noise)
    target = loss.target_value(rows)
    lv = [rows["next"], rows["next", "next"], rows["next", "next", "next"]]
    for i in range(2):
        v = [soft_q_ref(i, lv[k]["observation"], noise[i][:, k * batch:(k + 1) * batch], beta) for k in range(3)]
        r = [lv[k]["reward"][:, 0] for k in range(3)]
        d3 = lv[2]["terminated"][:, 0].float()
        g1 = r[0] + GAMMA * v[0]
        g2 = r[0] + GAMMA * r[1] + GAMMA**2 * v[1]
        g3 = r[0] + GAMMA * r[1] + GAMMA**2 * r[2] + GAMMA**3 * (1 - d3) * v[2]
        valid3 = lv[2]["transition_valid"][:, 0]
        expected = torch.where(valid3, torch.maximum(torch.maximum(g1, g2), g3), torch.maximum(g1, g2))
        torch.testing.assert_close(target[i], expected)


def test_n_step_with_two_steps_equals_two_step_loss():
    batch = 6
    rows = make_rows(batch=batch, seed=26, levels=3, valid2=[True, True, False, True, True, True],
                     terminated2=[False, True, False, False, False, False])
    rows["next", "next", "next", "transition_valid"] = flags([False] * batch)
    noise3 = make_noise(4, 3 * batch, seed=27)
    three = make_loss(TwoStepSD3Loss, beta=2.0, num_samples=4, num_steps=3)
    two = make_loss(TwoStepSD3Loss, beta=2.0, num_samples=4, num_steps=2)
    inject_noise(three, noise3)
    inject_noise(two, noise3[:, :, : 2 * batch])
    torch.testing.assert_close(three.target_value(rows), two.target_value(rows))
    torch.testing.assert_close(two.target_value(rows), torch.stack([two_step_ref(rows, i, noise3[:, :, : 2 * batch], 2.0) for i in range(2)]))
    # and n = 1 is plain SD3
    one = make_loss(TwoStepSD3Loss, beta=2.0, num_samples=4, num_steps=1)
    sd3 = make_loss(beta=2.0, num_samples=4)
    inject_noise(one, noise3[:, :, :batch])
    inject_noise(sd3, noise3[:, :, :batch])
    torch.testing.assert_close(one.target_value(rows), sd3.target_value(rows))


def test_two_step_on_builder_rows_and_set_keys():
    env_rows, steps = 2, 5
    done = torch.zeros(env_rows, steps, 1, dtype=torch.bool)
    done[0, 1] = True
    g = torch.Generator().manual_seed(30)
    batch = TensorDict({
        "observation": torch.randn(env_rows, steps, OBS_DIM, generator=g),
        "action": torch.rand(env_rows, steps, ACT_DIM, generator=g) * 2 - 1,
        "next": {"observation": torch.randn(env_rows, steps, OBS_DIM, generator=g),
                 "reward": torch.randn(env_rows, steps, 1, generator=g),
                 "guide_reward": torch.randn(env_rows, steps, 1, generator=g),
                 "done": done, "terminated": done.clone(), "truncated": torch.zeros_like(done)},
    }, [env_rows, steps])
    rows = NStepTransitionBuilder(2)(batch)
    loss = make_loss(TwoStepSD3Loss, beta=1.0, num_samples=3)
    noise = make_noise(3, 2 * rows.shape[0], seed=31)
    inject_noise(loss, noise)
    torch.testing.assert_close(loss.target_value(rows), torch.stack([two_step_ref(rows, i, noise, 1.0) for i in range(2)]))
    loss.set_keys(reward="guide_reward")
    assert ("next", "next", "guide_reward") in loss.in_keys
    renamed = rows.clone()
    renamed["next", "reward"] = renamed["next", "guide_reward"]
    renamed["next", "next", "reward"] = renamed["next", "next", "guide_reward"]
    torch.testing.assert_close(loss.target_value(rows), torch.stack([two_step_ref(renamed, i, noise, 1.0) for i in range(2)]))
    out = loss(rows)
    assert torch.isfinite(out["loss_qvalue"]) and torch.isfinite(out["loss_actor"])


def test_two_step_missing_layout_and_bad_options_raise():
    rows = make_rows(levels=2)
    loss = make_loss(TwoStepSD3Loss, num_steps=3)
    with pytest.raises(ValueError, match="NStepTransitionBuilder"):
        loss.target_value(rows)
    no_flag = rows.clone()
    del no_flag["next", "next", "transition_valid"]
    with pytest.raises(ValueError, match="transition_valid"):
        make_loss(TwoStepSD3Loss).target_value(no_flag)
    with pytest.raises(ValueError, match="num_steps"):
        make_loss(TwoStepSD3Loss, num_steps=0)
    with pytest.raises(ValueError, match="operator"):
        make_loss(TwoStepSD3Loss, operator="mean")


def test_two_step_never_continues_past_a_done_step_even_if_flagged_valid():
    # a row built by hand with an inconsistent flag: s' is truncated but level 2 says valid
    rows = make_rows(batch=2, seed=40, truncated=[True, False], valid2=[True, True])
    rows["next", "next", "reward"][0] = 10.0  # continuing would clearly win the max
    loss = make_loss(TwoStepSD3Loss, beta=1.0, num_samples=3)
    noise = make_noise(3, 4, seed=41)
    inject_noise(loss, noise)
    target = loss.target_value(rows)
    for i in range(2):
        v1 = soft_q_ref(i, rows["next", "observation"], noise[i][:, :2], 1.0)
        torch.testing.assert_close(target[i, 0], rows["next", "reward"][0, 0] + GAMMA * v1[0])
