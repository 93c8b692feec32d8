"""Scaling what the learner sees.

* ``network.obs_norm``: the networks' observation normaliser — its function, its fit into every
  copy of a loss's networks, and its life in a run (fitted once from the warm-up, frozen, kept by
  checkpoints, resumes and the acting copy). The fast update path with it is checked against the
  vmap path in tests/test_fast_updates.py (``obsnorm`` networks).
* ``optim.reward_scale``: an update with scale s is the update on rewards times s; value
  estimates come back in the env's units.
"""

import os
import signal

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictParams

from fsc_torchrl.modules import ObservationNormalizer, fit_observation_norm
from fsc_torchrl.modules.observation_norm import is_fitted, observation_statistics
from fsc_torchrl.training import Trainer, compose_config, make_algorithm, resume_config, specs_from_config, train
from fsc_torchrl.training.agent import load_agent
from fsc_torchrl.training.config import validate_config

from test_training import tiny


@pytest.fixture(autouse=True)
def _single_torch_thread():
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


def test_normalizer_only_clips_until_fitted_then_standardises_and_clips():
    norm = ObservationNormalizer(3, clip=2.0)
    x = torch.tensor([[1.0, 5.0, -3.0, 7.0], [3.0, 5.0, 1.0, -7.0]])  # 3 observed features + 1 passed through
    torch.testing.assert_close(norm(x), torch.tensor([[1.0, 2.0, -2.0, 7.0], [2.0, 2.0, 1.0, -7.0]]))
    observations = torch.tensor([[0.0, 5.0, -1.0], [2.0, 5.0, 1.0], [4.0, 5.0, 3.0]])
    assert fit_observation_norm(norm, observations) == 3
    # mean (2, 5, 1); std (2, 0 -> 1: constant feature, centred only, 2)
    torch.testing.assert_close(norm.obs_loc, torch.tensor([2.0, 5.0, 1.0]))
    torch.testing.assert_close(norm.obs_scale, torch.tensor([2.0, 1.0, 2.0]))
    assert float(norm.obs_count) == 3
    expected = torch.tensor([[-0.5, 0.0, -2.0, 7.0], [0.5, 0.0, 0.0, -7.0]])  # -2 is the clip of (-3 - 1) / 2
    torch.testing.assert_close(norm(x), expected)


def test_bad_statistics_are_refused():
    norm = ObservationNormalizer(3)
    with pytest.raises(ValueError, match="width 3"):
        fit_observation_norm(norm, torch.randn(10, 4))
    with pytest.raises(ValueError, match="non-finite"):
        fit_observation_norm(norm, torch.tensor([[0.0, 1.0, float("nan")], [1.0, 2.0, 3.0]]))
    with pytest.raises(ValueError, match="at least 2 rows"):
        observation_statistics(torch.randn(1, 3))
    with pytest.raises(ValueError, match="positive integer"):
        ObservationNormalizer(0)
    with pytest.raises(ValueError, match="network.obs_norm must be true or false, got 'yes'"):
        validate_config(compose_config(["network.obs_norm=yes"]))


@pytest.mark.parametrize("algo", ["td3", "two_step_sd3", "sac", "ppo"])
def test_fit_reaches_every_copy_of_the_loss_networks(algo):
    cfg = compose_config([f"algo={algo}", "network.hidden=[16,16]", "target_samples=3", "network.obs_norm=true"])
    specs = specs_from_config(cfg)
    algorithm = make_algorithm(cfg, specs)
    loss = algorithm.loss
    obs = TensorDict({"observation": 3.0 + 2.0 * torch.randn(8, specs.observation_dim)}, [8])
    before = algorithm.policy(obs.clone())["action" if algo in ("td3", "two_step_sd3") else "loc"]
    assert not is_fitted(loss)
    data = 3.0 + 2.0 * torch.randn(500, specs.observation_dim)
    fit_observation_norm(loss, data)
    assert is_fitted(loss)
    mean, std = observation_statistics(data)
    copies = 0
    for params in [m for m in loss.modules() if isinstance(m, TensorDictParams)]:
        for key in params.keys(True, True):
            if key[-1] == "obs_loc":
                leaf = params.get(key)
                torch.testing.assert_close(leaf, mean.expand_as(leaf))
                copies += leaf.reshape(-1, leaf.shape[-1]).shape[0]
    # actors and critics, their twins and their targets
    assert copies == {"td3": 1 + 1 + 2 + 2, "two_step_sd3": 2 + 2 + 2 + 2, "sac": 1 + 2 + 2, "ppo": 1 + 1}[algo]
    after = algorithm.policy(obs.clone())["action" if algo in ("td3", "two_step_sd3") else "loc"]
    assert not torch.allclose(before, after)  # the acting policy reads the statistics


def _replay_statistics(trainer):
    rows = trainer.buffers["task"][: len(trainer.buffers["task"])]
    return observation_statistics(rows["observation"])


def _actor_stats(loss):
    params = loss.actor_network_params
    key = next(k for k in params.keys(True, True) if k[-1] == "obs_loc")
    return params.get(key).clone(), params.get(key[:-1] + ("obs_scale",)).clone()


def test_a_run_fits_the_statistics_once_from_the_warm_up_and_resume_keeps_them(tmp_path):
    seen = {}

    def watch(trainer):
        if trainer.counters.frames == 200:  # optim.learning_starts = init_random_frames: fitted here
            seen["fit"] = _replay_statistics(trainer)
            seen["frames"] = trainer.counters.frames
            seen["stats"] = _actor_stats(trainer.algorithm.loss)
        if trainer.counters.frames == 400:
            seen["at_stop"] = _actor_stats(trainer.algorithm.loss)
            os.kill(os.getpid(), signal.SIGINT)

    run_dir = tmp_path / "run"
    extra = ["network.obs_norm=true", "collector.total_frames=600"]
    part = train(tiny(run_dir, *extra), on_batch=watch)
    assert part["interrupted"] and seen["frames"] == 200
    mean, std = seen["fit"]
    torch.testing.assert_close(seen["stats"][0], mean.expand_as(seen["stats"][0]))
    torch.testing.assert_close(seen["stats"][1], std.expand_as(seen["stats"][1]))
    for got, fitted in zip(seen["at_stop"], seen["stats"]):  # frozen: later rows do not move them
        assert torch.equal(got, fitted)

    trainer = Trainer(resume_config(tiny(run_dir, f"resume={run_dir}", *extra)))
    for got, fitted in zip(_actor_stats(trainer.algorithm.loss), seen["stats"]):
        assert torch.equal(got, fitted)
    summary = trainer.run()
    assert summary["frames"] == 600 and not summary["interrupted"]
    agent = load_agent(run_dir)
    for got, fitted in zip(_actor_stats(agent.algorithm.loss), seen["stats"]):
        assert torch.equal(got, fitted)  # not refitted after the resume


def test_ppo_fits_on_its_first_batch(tmp_path):
    run_dir = tmp_path / "ppo"
    summary = train(tiny(run_dir, "algo=ppo", "algo.epochs=1", "network.obs_norm=true", "collector.total_frames=200"))
    assert summary["updates"] > 0
    loss = load_agent(run_dir).algorithm.loss
    counts = [loss.actor_network_params.get(k) for k in loss.actor_network_params.keys(True, True) if k[-1] == "obs_count"]
    assert [float(c) for c in counts] == [100.0]  # collector.frames_per_batch


def test_the_acting_copy_of_the_simulator_process_receives_the_statistics():
    """Async collection acts with a copy refreshed from the trained weights between batches
    (SnapshotAsyncCollector): the copy must carry the fitted statistics, which are buffers."""
    from fsc_torchrl.training.collection import copy_for_acting

    cfg = compose_config(["algo=two_step_sd3", "network.hidden=[16,16]", "target_samples=3", "network.obs_norm=true"])
    specs = specs_from_config(cfg)
    algorithm = make_algorithm(cfg, specs)
    acting, core = copy_for_acting(algorithm.policy, lambda c: c)
    fit_observation_norm(algorithm.loss, 1.0 + 4.0 * torch.randn(300, specs.observation_dim))
    obs = TensorDict({"observation": torch.randn(6, specs.observation_dim)}, [6])
    assert not torch.allclose(acting(obs.clone())["action"], algorithm.policy(obs.clone())["action"])
    with torch.no_grad():  # what SnapshotAsyncCollector.update_policy_weights_ does between batches
        TensorDict.from_module(core).update_(TensorDict.from_module(algorithm.policy))
    torch.testing.assert_close(acting(obs.clone())["action"], algorithm.policy(obs.clone())["action"])


# -- optim.reward_scale ------------------------------------------------------------------------------
def _two_step_rows(num_rows=32, seed=0):
    from fsc_torchrl.training.update_benchmark import random_rows

    cfg = compose_config(["algo=two_step_sd3", "network.hidden=[16,16]", "target_samples=3"])
    specs = specs_from_config(cfg)
    torch.manual_seed(seed)
    return cfg, specs, random_rows(cfg, specs.observation_dim, specs.action_spec, 2, num_rows=num_rows)


def _reward_keys(td):
    return [k for k in td.keys(True, True) if isinstance(k, tuple) and k[-1] == "reward"]


def test_reward_scale_is_the_update_on_scaled_rewards_and_q_comes_back_in_env_units():
    cfg, specs, rows = _two_step_rows()
    assert len(_reward_keys(rows)) == 2  # both levels of the two-step rows
    scaled_cfg = compose_config(["algo=two_step_sd3", "network.hidden=[16,16]", "target_samples=3",
                                 "optim.reward_scale=0.1"])
    torch.manual_seed(1)
    scaled = make_algorithm(scaled_cfg, specs)
    torch.manual_seed(1)
    plain = make_algorithm(cfg, specs)
    assert scaled.reward_scale == 0.1 and plain.reward_scale == 1.0
    by_hand = rows.clone()
    for key in _reward_keys(by_hand):
        by_hand.set(key, by_hand.get(key) * 0.1)
    kept = rows.clone()
    for _ in range(3):
        torch.manual_seed(2)
        scaled.update(rows)
        torch.manual_seed(2)
        plain.update(by_hand)
    assert (rows == kept).all()  # the caller's rows (the replay's) are not scaled in place
    for (key, a), b in zip(scaled.loss.state_dict().items(), plain.loss.state_dict().values()):
        torch.testing.assert_close(a, b, msg=key)
    q_plain, q_scaled = plain.q_value(rows), scaled.q_value(rows)
    torch.testing.assert_close(q_scaled, q_plain / 0.1)


@pytest.mark.parametrize("value", ["0", "-1.0", "inf", "true"])
def test_bad_reward_scale_is_refused(value):
    with pytest.raises(ValueError, match="optim.reward_scale must be a positive finite number"):
        validate_config(compose_config([f"optim.reward_scale={value}"]))
