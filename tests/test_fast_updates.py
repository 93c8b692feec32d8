"""The lean update path computes the same math as TorchRL's vmap path and as plain PyTorch.

* :class:`~fsc_torchrl.objectives.stacked_mlp.StackedMLP` against the generic ``vmap`` path of
  the same loss (same parameters, same noise draws): targets, losses and every parameter's
  gradient, on hand-built one-, two- and three-step rows with terminations, truncations and
  invalid levels, for ReLU, Tanh and LayerNorm MLPs;
* :class:`~fsc_torchrl.objectives.FastTD3Loss` against TorchRL's ``TD3Loss``;
* each algorithm's ``update`` against its plain-PyTorch reference
  (:mod:`fsc_torchrl.training.reference_updates`) over a few updates from the same weights;
* :class:`~fsc_torchrl.objectives.ForeachSoftUpdate` against ``SoftUpdate``, and the allocator
  settings.
"""

import copy

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import MLP, ValueOperator
from torchrl.objectives import SoftUpdate, TD3Loss

from fsc_torchrl.modules import ObservationNormalizer, ScaledTanh, fit_observation_norm
from fsc_torchrl.objectives import FastTD3Loss, ForeachSoftUpdate, SD3Loss, StackedMLP, TwinActorPolicy, TwoStepSD3Loss
from fsc_torchrl.training import compose_config, make_algorithm, specs_from_config
from fsc_torchrl.training.allocator import keep_freed_memory_for_reuse
from fsc_torchrl.training.reference_updates import make_reference_update
from fsc_torchrl.training.update_benchmark import random_rows

OBS, ACT, HIDDEN = 5, 2, 16
LOW, HIGH = -1.0, 2.0
TOL = dict(rtol=1e-5, atol=1e-6)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def networks(kind="relu", seed=0):
    """Actor and critic MLPs; ``obsnorm``: ReLU ones starting with an ObservationNormalizer of the
    observation (fitted statistics, a clip that some inputs reach)."""
    torch.manual_seed(seed)
    options = {"relu": dict(activation_class=nn.ReLU), "obsnorm": dict(activation_class=nn.ReLU),
               "tanh": dict(activation_class=nn.Tanh),
               "layernorm": dict(activation_class=nn.ELU, norm_class=nn.LayerNorm,
                                 norm_kwargs={"normalized_shape": HIDDEN})}[kind]
    actor_mlp = MLP(OBS, ACT, num_cells=[HIDDEN, HIDDEN], **options)
    critic_mlp = MLP(OBS + ACT, 1, num_cells=[HIDDEN, HIDDEN], **options)
    if kind == "obsnorm":
        stats = TensorDict({"observation": 0.3 + 0.5 * torch.randn(64, OBS)}, [64])
        for net in (actor_mlp, critic_mlp):
            net.insert(0, ObservationNormalizer(OBS, clip=1.5))
            fit_observation_norm(net, stats["observation"])
    actor = TensorDictModule(nn.Sequential(actor_mlp, ScaledTanh(torch.full((ACT,), LOW), torch.full((ACT,), HIGH))),
                             in_keys=["observation"], out_keys=["action"])
    critic = ValueOperator(critic_mlp, in_keys=["observation", "action"])
    return actor, critic


def flags(values):
    return torch.tensor(values, dtype=torch.bool).reshape(-1, 1)


def rows(levels=2, batch=6, seed=0):
    """Rows with a termination and a truncation at s', invalid levels, a termination at s''."""
    g = torch.Generator().manual_seed(seed)
    term = [[True, False, False, False, False, False], [False, False, True, False, False, False]]
    trunc = [[False, True, False, False, False, False], [False, False, False, True, False, False]]
    valid = [[True] * batch, [False, False, True, True, False, True]]
    block = None
    for k in range(levels, 0, -1):
        t = term[k - 1] if k <= 2 else [False] * batch
        tr = trunc[k - 1] if k <= 2 else [False, False, False, False, False, True]
        v = valid[k - 1] if k <= 2 else [True, False, True, False, True, True]
        level = TensorDict({"observation": torch.randn(batch, OBS, generator=g), "reward": torch.randn(batch, 1, generator=g),
                            "terminated": flags(t), "truncated": flags(tr), "done": flags(t) | flags(tr),
                            "transition_valid": flags(v)}, [batch])
        if block is not None:
            level["action"] = LOW + (HIGH - LOW) * torch.rand(batch, ACT, generator=g)
            level["next"] = block
        block = level
    return TensorDict({"observation": torch.randn(batch, OBS, generator=g),
                       "action": LOW + (HIGH - LOW) * torch.rand(batch, ACT, generator=g), "next": block}, [batch])


def sd3_loss(cls=SD3Loss, kind="relu", **kwargs):
    actor, critic = networks(kind)
    kwargs = {"num_samples": 4, "beta": 3.0, **kwargs}
    loss = cls(actor, critic, bounds=(LOW, HIGH), **kwargs)
    loss.make_value_estimator(gamma=0.9)
    SoftUpdate(loss, tau=0.1)
    with torch.no_grad():  # targets differ from the trained parameters
        for p in loss.target_actor_network_params.values(True, True):
            p.add_(0.01 * torch.randn_like(p))
        for p in loss.target_qvalue_network_params.values(True, True):
            p.add_(0.01 * torch.randn_like(p))
    return loss


def run_losses(loss, td, fast=None):
    """Targets, both losses and every gradient, with the noise drawn from seed 7 (``fast``: the
    path to take; None for a loss without a fast path, e.g. TorchRL's own)."""
    if fast is not None:
        loss.fast_path = fast
        assert loss.fast_path_active == fast
    grads = {}
    torch.manual_seed(7)
    value_loss, meta = loss.value_loss(td.clone())
    loss.zero_grad(set_to_none=True)
    value_loss.backward()
    grads.update({("q",) + k: p.grad.clone() for k, p in loss.qvalue_network_params.items(True, True) if p.grad is not None})
    actor_loss, actor_meta = loss.actor_loss(td.clone())
    loss.zero_grad(set_to_none=True)
    actor_loss.backward()
    grads.update({("a",) + k: p.grad.clone() for k, p in loss.actor_network_params.items(True, True) if p.grad is not None})
    loss.zero_grad(set_to_none=True)
    values = {"value_loss": value_loss.detach(), "actor_loss": actor_loss.detach(), **{k: v.detach() for k, v in meta.items()},
              **{k: v.detach() for k, v in actor_meta.items()}}
    return values, grads


def assert_same(fast, generic):
    values_f, grads_f = fast
    values_g, grads_g = generic
    assert values_f.keys() == values_g.keys() and grads_f.keys() == grads_g.keys()
    for key in values_f:
        torch.testing.assert_close(values_f[key], values_g[key], **TOL, msg=key)
    for key in grads_f:
        torch.testing.assert_close(grads_f[key], grads_g[key], **TOL, msg=str(key))
    assert len(grads_f) >= 10  # every weight and bias of actors and critics


# -- StackedMLP against vmap --------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["relu", "tanh", "layernorm", "obsnorm"])
def test_sd3_fast_path_matches_vmap_path(kind):
    loss = sd3_loss(kind=kind)
    td = rows(levels=1)
    assert_same(run_losses(loss, td, True), run_losses(loss, td, False))


@pytest.mark.parametrize("num_steps, operator", [(2, "max"), (2, "nstep"), (3, "max")])
@pytest.mark.parametrize("kind", ["relu", "layernorm", "obsnorm"])
def test_multistep_fast_path_matches_vmap_path(kind, num_steps, operator):
    loss = sd3_loss(TwoStepSD3Loss, kind=kind, num_steps=num_steps, operator=operator)
    td = rows(levels=num_steps)
    fast, generic = run_losses(loss, td, True), run_losses(loss, td, False)
    assert_same(fast, generic)
    # the rows' flags matter: terminated at s' -> y = r
    torch.testing.assert_close(fast[0]["target_value"][:, 0], td["next", "reward"][0, 0].expand(2))


def test_fast_path_with_hard_max_and_importance_sampling_and_2d_batch():
    loss = sd3_loss(TwoStepSD3Loss, beta=float("inf"))
    td = rows(levels=2)
    assert_same(run_losses(loss, td, True), run_losses(loss, td, False))
    loss = sd3_loss(importance_sampling=True)
    td = rows(levels=1, batch=6).reshape(2, 3)
    assert_same(run_losses(loss, td, True), run_losses(loss, td, False))


def test_twin_actor_policy_is_the_same_on_both_paths():
    loss = sd3_loss()
    states = TensorDict({"observation": torch.randn(32, OBS)}, [32])
    loss.fast_path = True
    fast = TwinActorPolicy(loss)(states.clone())["action"]
    loss.fast_path = False
    torch.testing.assert_close(fast, TwinActorPolicy(loss)(states.clone())["action"], **TOL)
    unbatched = TensorDict({"observation": torch.randn(OBS)}, [])
    loss.fast_path = True
    assert TwinActorPolicy(loss)(unbatched)["action"].shape == (ACT,)


def test_stacked_mlp_understands_mlps_and_refuses_the_rest():
    actor, critic = networks("layernorm")
    assert StackedMLP.from_module(actor) is not None and StackedMLP.from_module(critic) is not None
    dropout = TensorDictModule(nn.Sequential(nn.Linear(OBS, 3), nn.Dropout(0.1)), ["observation"], ["action"])
    assert StackedMLP.from_module(dropout) is None
    two_inputs = TensorDictModule(nn.Sequential(nn.Linear(OBS + ACT, 1)), ["observation", "action"], ["value"])
    assert StackedMLP.from_module(two_inputs) is None  # nn.Sequential cannot take two inputs
    tanh_first = TensorDictModule(nn.Sequential(nn.Tanh(), nn.Linear(OBS, 3)), ["observation"], ["action"])
    plan = StackedMLP.from_module(tanh_first)
    x = torch.randn(4, OBS)
    with torch.no_grad():
        out = plan(plan.leaves(TensorDict.from_module(tanh_first)), [x.clone()], stacked=False)
        kept = x.clone()
        plan(plan.leaves(TensorDict.from_module(tanh_first)), [x], stacked=False)
    torch.testing.assert_close(x, kept)  # in-place activations never overwrite an input
    torch.testing.assert_close(out, tanh_first.module(x))


def test_fedg_networks_keep_the_vmap_path():
    cfg = compose_config(["fedg=on", "algo=sd3", "network.hidden=[16,16]", "target_samples=3"])
    algorithm = make_algorithm(cfg, specs_from_config(cfg))
    assert not algorithm.loss.fast_path_active
    plain = compose_config(["algo=sd3", "network.hidden=[16,16]", "target_samples=3"])
    assert make_algorithm(plain, specs_from_config(plain)).loss.fast_path_active


# -- FastTD3Loss against TD3Loss ------------------------------------------------------------------
def td3_losses(kind="relu"):
    out = []
    for cls in (FastTD3Loss, TD3Loss):
        actor, critic = networks(kind)
        loss = cls(actor, critic, bounds=(LOW, HIGH), loss_function="l2")
        loss.make_value_estimator(gamma=0.9)
        SoftUpdate(loss, tau=0.1)
        out.append(loss)
    out[1].load_state_dict(out[0].state_dict())
    return out


@pytest.mark.parametrize("kind", ["relu", "layernorm", "obsnorm"])
def test_fast_td3_matches_torchrl_td3(kind):
    fast, torchrl_loss = td3_losses(kind)
    assert fast.fast_path_active
    assert fast.state_dict().keys() == torchrl_loss.state_dict().keys()
    td = rows(levels=1)
    values, grads = run_losses(fast, td, True)
    # the lean path also reports the actor's pre-tanh diagnostics (fsc_torchrl.objectives.action_penalty)
    assert {"pretanh_abs", "saturated_fraction"} <= values.keys()
    values = {k: v for k, v in values.items() if k not in ("pretanh_abs", "saturated_fraction")}
    assert_same((values, grads), run_losses(torchrl_loss, td))
    torch.manual_seed(3)
    out_fast = fast(td.clone())
    torch.manual_seed(3)
    out_ref = torchrl_loss(td.clone())
    for key in ("loss_actor", "loss_qvalue", "target_value"):
        torch.testing.assert_close(out_fast[key], out_ref[key], **TOL)


def test_fast_sac_matches_torchrl_sac():
    from torchrl.objectives import SACLoss

    from fsc_torchrl.objectives import FastSACLoss

    cfg = compose_config(["experiment=cpu/scoop_balls", "algo=sac", "network.hidden=[32,24]"])
    specs = specs_from_config(cfg)
    torch.manual_seed(0)
    fast = make_algorithm(cfg, specs).loss
    assert isinstance(fast, FastSACLoss) and fast.fast_path_active
    reference = SACLoss(fast.actor_network, fast.qvalue_network, num_qvalue_nets=2, loss_function="l2",
                        action_spec=specs.action_spec)
    reference.make_value_estimator(gamma=0.99)
    SoftUpdate(reference, tau=0.005)
    reference.load_state_dict(fast.state_dict())
    assert reference.state_dict().keys() == fast.state_dict().keys()
    td = random_rows(cfg, specs.observation_dim, specs.action_spec, 1, num_rows=64)
    outputs, grads = [], []
    for loss in (fast, reference):
        torch.manual_seed(5)
        out = loss(td.clone())
        loss.zero_grad(set_to_none=True)
        (out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]).backward()
        outputs.append(out.detach())
        grads.append({k: p.grad for k, p in loss.named_parameters() if p.grad is not None})
    for key in ("loss_actor", "loss_qvalue", "loss_alpha", "entropy"):
        torch.testing.assert_close(outputs[0][key], outputs[1][key], **TOL)
    assert grads[0].keys() == grads[1].keys() and len(grads[0]) >= 13
    for key in grads[0]:
        torch.testing.assert_close(grads[0][key], grads[1][key], **TOL, msg=key)


# -- ours against plain PyTorch ---------------------------------------------------------------------
REFERENCE_ALGOS = ["td3", "sd3", "two_step_sd3", "n_step_sd3", "2sd3", "sac"]


@pytest.mark.parametrize("algo", REFERENCE_ALGOS)
def test_updates_match_the_plain_pytorch_reference(algo):
    cfg = compose_config(["experiment=cpu/scoop_balls", f"algo={algo}", "network.hidden=[32,24]", "target_samples=5",
                          "optim.batch_size=64"])
    specs = specs_from_config(cfg)
    torch.manual_seed(0)
    algorithm = make_algorithm(cfg, specs)
    reference = make_reference_update(algorithm)
    pool = random_rows(cfg, specs.observation_dim, specs.action_spec, algorithm.num_steps, num_rows=512)
    g = torch.Generator().manual_seed(1)
    for step in range(4):
        batch = pool[torch.randint(len(pool), (64,), generator=g)]
        torch.manual_seed(100 + step)
        algorithm.update(batch)
        torch.manual_seed(100 + step)
        reference.update(reference.batch_from_rows(batch))
    ours = {f"{name}.{'.'.join(key)}": value for name in ("actor_network_params", "target_actor_network_params",
                                                           "qvalue_network_params", "target_qvalue_network_params")
            if name in algorithm.loss._modules for key, value in getattr(algorithm.loss, name).items(True, True)}
    ours["log_alpha"] = getattr(algorithm.loss, "log_alpha", None)
    theirs = reference.parameters_by_name()
    assert theirs and set(theirs) <= set(ours)
    for name, value in theirs.items():
        torch.testing.assert_close(ours[name].detach(), value, rtol=1e-5, atol=1e-5, msg=name)
    start = make_reference_update(make_algorithm(cfg, specs)).parameters_by_name()
    assert any(not torch.allclose(start[n], theirs[n]) for n in theirs)  # the updates did move the weights


# -- building blocks ------------------------------------------------------------------------------------
def test_foreach_soft_update_matches_soft_update():
    losses = [sd3_loss(), sd3_loss()]
    updaters = [ForeachSoftUpdate(losses[0], tau=0.2), SoftUpdate(losses[1], tau=0.2)]
    with torch.no_grad():
        for loss in losses:
            for p in loss.actor_network_params.values(True, True):
                p.mul_(1.5)
    for updater in updaters:
        updater.step()
    for name in ("target_actor_network_params", "target_qvalue_network_params"):
        for key, value in getattr(losses[0], name).items(True, True):
            torch.testing.assert_close(value, getattr(losses[1], name).get(key))


def test_allocator_settings_are_idempotent():
    first = keep_freed_memory_for_reuse()
    assert isinstance(first, bool) and keep_freed_memory_for_reuse() == first


def test_fast_path_and_shared_actor_survive_a_dtype_move():
    actor, critic = networks()
    loss = SD3Loss(actor, critic, bounds=(LOW, HIGH), num_samples=4)
    loss.make_value_estimator(gamma=0.9)
    SoftUpdate(loss, tau=0.1)
    run_losses(loss, rows(levels=1), True)  # fills the caches
    loss.double()
    td = rows(levels=1).apply(lambda x: x.double() if x.is_floating_point() else x)
    assert_same(run_losses(loss, td, True), run_losses(loss, td, False))
    weight = actor.module[0][0].weight
    assert weight.dtype == torch.float64
    assert weight.data_ptr() == loss.actor_network_params["module", "0", "0", "weight"].data_ptr()
    copy.deepcopy(loss)  # the cached leaves do not break copying


# -- PPO: FastClipPPOLoss against ClipPPOLoss, one minibatch step against plain PyTorch -------------
PPO_VARIANTS = {
    "preset": [],  # normalize_advantage, l2 critic, critic_coeff 0.5, no entropy bonus, max_grad_norm 0.5
    "entropy_smooth_l1": ["algo.entropy_coeff=0.01", "algo.loss_critic_type=smooth_l1", "algo.normalize_advantage=false",
                          "algo.critic_coeff=1.0"],
}


def ppo_setup(*overrides, num_rows=256):
    """A PPO algorithm (hidden 32-24) and on-policy rows its policy drew, with GAE advantages."""
    from fsc_torchrl.training.update_benchmark import on_policy_rows

    cfg = compose_config(["experiment=cpu/scoop_balls", "algo=ppo", "network.hidden=[32,24]", *overrides])
    specs = specs_from_config(cfg)
    torch.manual_seed(0)
    algorithm = make_algorithm(cfg, specs)
    return cfg, specs, algorithm, on_policy_rows(algorithm, specs.observation_dim, num_rows=num_rows)


def torchrl_clip_ppo(fast, **kwargs):
    from torchrl.objectives import ClipPPOLoss

    options = dict(clip_epsilon=float(fast.clip_epsilon), entropy_bonus=fast.entropy_bonus,
                   entropy_coeff=float(fast.entropy_coeff), critic_coeff=float(fast.critic_coeff),
                   loss_critic_type=fast.loss_critic_type, normalize_advantage=fast.normalize_advantage, **kwargs)
    reference = ClipPPOLoss(copy.deepcopy(fast.actor_network), copy.deepcopy(fast.critic_network), **options)
    reference.load_state_dict(fast.state_dict())
    return reference


def ppo_outputs(loss, td, seed=5):
    torch.manual_seed(seed)
    out = loss(td.clone())
    total = out["loss_objective"] + out["loss_critic"]
    if "loss_entropy" in out.keys():
        total = total + out["loss_entropy"]
    loss.zero_grad(set_to_none=True)
    total.backward()
    grads = {k: p.grad.clone() for k, p in loss.named_parameters() if p.grad is not None}
    loss.zero_grad(set_to_none=True)
    return out.detach(), grads


@pytest.mark.parametrize("variant", sorted(PPO_VARIANTS))
@pytest.mark.parametrize("clip_value", [None, 0.2])
def test_fast_clip_ppo_matches_torchrl_clip_ppo(variant, clip_value):
    from torchrl.objectives import ClipPPOLoss

    from fsc_torchrl.objectives import FastClipPPOLoss

    _, _, algorithm, rows = ppo_setup(*PPO_VARIANTS[variant])
    fast = algorithm.loss
    assert isinstance(fast, FastClipPPOLoss) and fast.fast_path_active
    if clip_value is not None:  # the loss option (not in the algo config): value clipping against the stored state_value
        fast = FastClipPPOLoss(fast.actor_network, fast.critic_network, clip_value=clip_value,
                               clip_epsilon=float(fast.clip_epsilon), entropy_bonus=fast.entropy_bonus,
                               entropy_coeff=float(fast.entropy_coeff), critic_coeff=float(fast.critic_coeff),
                               loss_critic_type=fast.loss_critic_type, normalize_advantage=fast.normalize_advantage)
        assert fast.fast_path_active
    with torch.no_grad():  # the policy moved since it drew the actions: ratios on both sides of the clip range
        for p in fast.actor_network_params.values(True, True):
            p.add_(0.2 * torch.randn_like(p))
    reference = torchrl_clip_ppo(fast, clip_value=clip_value)
    assert type(reference) is ClipPPOLoss and reference.state_dict().keys() == fast.state_dict().keys()
    for td in (rows[:64], rows[:64].reshape(4, 16)):  # a minibatch, and a [B, T] batch
        (ours, grads_ours), (theirs, grads_theirs) = ppo_outputs(fast, td), ppo_outputs(reference, td)
        assert set(ours.keys()) == set(theirs.keys()) >= {"loss_objective", "loss_critic", "clip_fraction", "ESS",
                                                         "kl_approx", "max_ratio", "mean_ratio", "explained_variance"}
        assert ("loss_entropy" in ours.keys()) == fast.entropy_bonus
        assert ("value_clip_fraction" in ours.keys()) == (clip_value is not None)
        for key in theirs.keys():
            torch.testing.assert_close(ours[key], theirs[key], **TOL, msg=key)
        assert 0.0 < float(ours["clip_fraction"]) < 1.0  # the clipped and the unclipped branch both ran
        # every weight and bias of both networks: 3 Linear layers x 2 x 2
        assert grads_ours.keys() == grads_theirs.keys() and len(grads_ours) == 12
        for key in grads_ours:
            torch.testing.assert_close(grads_ours[key], grads_theirs[key], **TOL, msg=key)


def test_fast_clip_ppo_falls_back_to_torchrl():
    _, _, algorithm, rows = ppo_setup()
    fast = algorithm.loss
    td = rows[:64]
    reference = torchrl_clip_ppo(fast)
    lean, _ = ppo_outputs(fast, td)
    fast.fast_path = False
    assert not fast.fast_path_active
    generic, _ = ppo_outputs(fast, td)
    theirs, _ = ppo_outputs(reference, td)
    for key in theirs.keys():
        torch.testing.assert_close(generic[key], theirs[key], **TOL, msg=key)
        torch.testing.assert_close(lean[key], theirs[key], **TOL, msg=key)
    fast.fast_path = True
    # no advantage in the input: the value estimator runs inside the loss, TorchRL's code
    fast.make_value_estimator(gamma=0.99, lmbda=0.95)
    reference.make_value_estimator(gamma=0.99, lmbda=0.95)
    raw = td.exclude("advantage", "value_target", "state_value", ("next", "state_value"))
    ours, theirs = ppo_outputs(fast, raw), ppo_outputs(reference, raw)
    for key in theirs[0].keys():
        torch.testing.assert_close(ours[0][key], theirs[0][key], **TOL, msg=key)


@pytest.mark.parametrize("variant", sorted(PPO_VARIANTS))
def test_ppo_update_matches_the_plain_pytorch_reference(variant):
    from fsc_torchrl.training.update_benchmark import _minibatches

    cfg, specs, algorithm, rows = ppo_setup(*PPO_VARIANTS[variant], num_rows=512)
    reference = make_reference_update(algorithm)
    batches = _minibatches(rows, algorithm.minibatch_size, 6, torch.Generator().manual_seed(1))
    for step, batch in enumerate(batches):
        torch.manual_seed(100 + step)
        logged = algorithm.update(batch)
        torch.manual_seed(100 + step)
        reference.update(reference.batch_from_rows(batch))
    assert set(logged) == {"loss/objective", "loss/critic"} and algorithm.num_updates == 6
    ours = {f"{name}.{'.'.join(key)}": value for name in ("actor_network_params", "critic_network_params")
            for key, value in getattr(algorithm.loss, name).items(True, True)}
    theirs = reference.parameters_by_name()
    assert len(theirs) == 12 and set(theirs) <= set(ours)
    for name, value in theirs.items():
        torch.testing.assert_close(ours[name].detach(), value, rtol=1e-5, atol=1e-5, msg=name)
    _, _, fresh, _ = ppo_setup(*PPO_VARIANTS[variant], num_rows=8)
    start = make_reference_update(fresh).parameters_by_name()
    assert any(not torch.allclose(start[n], theirs[n]) for n in theirs)  # the updates did move the weights
