"""Collection overlapped with learning: the async collector's acting weights are a one-batch-old
snapshot whatever the timing, the trainer's async runs count frames and updates as sync runs do
(resume included), and async settings that cannot hold are refused before anything runs."""

import os
import signal
import time

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from countdown_env import CountdownEnv
from fsc_torchrl.training import compose_config, resume_config, train, validate_config
from fsc_torchrl.training.collection import (SnapshotAsyncCollector, StepTimer, copy_for_acting, resolve_mode,
                                             session_seed, simulator_threads)
from fsc_torchrl.training.checkpoint import list_checkpoints
from fsc_torchrl.training.loggers import read_scalar
from fsc_torchrl.training.trainer import Trainer
from torchrl.envs import TransformedEnv

from test_training import TINY as TINY_SYNC

TINY = [o for o in TINY_SYNC if not o.startswith("collector.mode=")]


def make_countdown_env():
    return CountdownEnv(num_envs=2)


class Gain(torch.nn.Module):
    """action = gain (one parameter), whatever the observation."""

    def __init__(self):
        super().__init__()
        self.gain = torch.nn.Parameter(torch.zeros(1))

    def forward(self, observation):
        return self.gain.expand(*observation.shape[:-1], 1)


def test_async_workers_act_with_the_weights_of_one_batch_ago():
    trained = TensorDictModule(Gain(), in_keys=["observation"], out_keys=["action"])
    acting, core = copy_for_acting(trained, lambda c: c)
    collector = SnapshotAsyncCollector([make_countdown_env], acting, acting_weights=TensorDict.from_module(core),
                                       trained_weights=TensorDict.from_module(trained), frames_per_batch=10,
                                       total_frames=60)
    seen = []
    try:
        for batch in collector:
            seen.append(batch["action"].flatten().unique().tolist())
            for _ in range(3):  # the learner writes the trained weights in place while the worker collects
                with torch.no_grad():
                    trained.module.gain.add_(1.0)
                time.sleep(0.02)
    finally:
        collector.shutdown()
    # batch b was collected with the weights after the updates of batches < b - 1: never a mix
    assert seen == [[0.0], [0.0], [3.0], [6.0], [9.0], [12.0]]


def test_step_timer_shares_each_step_time_among_the_envs():
    env = TransformedEnv(CountdownEnv(num_envs=3), StepTimer())
    td = env.rollout(2)
    seconds = td["next", "sim_seconds"]
    assert seconds.shape == (3, 2, 1) and (seconds > 0).all()
    assert torch.equal(seconds[0], seconds[1])  # one step's time, split evenly
    assert (td["sim_seconds"][:, 0] == 0).all()  # the reset is not simulation time


def test_session_seed_is_the_seed_first_and_new_streams_after():
    assert session_seed(3, 0) == 3
    assert session_seed(3, 400) != session_seed(3, 800) != 3


def resume_counts_like(overrides, run_dir, reference: dict, mode: str) -> dict:
    """Resume the run stopped at 400 frames in ``run_dir``; it must end with ``reference``'s frame,
    update and replay counts and one log row per 100-frame batch. Returns its summary."""
    assert list_checkpoints(run_dir)[-1].name == f"ckpt_{400:012d}"
    trainer = Trainer(resume_config(compose_config(overrides + [f"run_dir={run_dir}", f"resume={run_dir}"])))
    assert trainer.counters.frames == 400 and trainer.mode == mode
    resumed = trainer.run()
    for key in ("frames", "updates", "replay_size"):
        assert resumed[key] == reference[key], key
    steps, _ = read_scalar(run_dir, "train/updates")
    assert list(steps) == list(range(100, 601, 100))  # one entry per batch, none lost or repeated
    return resumed


def test_async_run_counts_like_a_sync_run_and_resumes(tmp_path):
    sync = train(compose_config(TINY + ["collector.mode=sync", f"run_dir={tmp_path / 'sync'}"]))
    kept = {}

    def interrupt(trainer):
        if trainer.counters.frames == 400:
            kept["rows"] = len(trainer.buffers["task"])
            os.kill(os.getpid(), signal.SIGINT)  # the learner checkpoints; the worker ignores SIGINT

    part_dir = tmp_path / "async"
    part = train(compose_config(TINY + ["collector.mode=async", f"run_dir={part_dir}"]), on_batch=interrupt)
    assert part["collector_mode"] == "async" and part["policy_lag_frames"] == 100
    assert part["interrupted"] and part["frames"] == 400
    resumed = resume_counts_like(TINY, part_dir, sync, mode="async")
    assert resumed["sim_s"] > 0 and resumed["learn_s"] > 0
    assert resumed["frames_per_s"] > 0 and resumed["updates_per_s"] > 0


def test_unknown_mode_and_settings_that_cannot_hold_are_refused(monkeypatch):
    with pytest.raises(ValueError, match="collector.mode 'overlap'"):
        validate_config(compose_config(["collector.mode=overlap"]))
    ppo = compose_config(["algo=ppo", "collector.mode=async"])
    with pytest.raises(ValueError, match="off-policy"):
        resolve_mode(ppo.collector, on_policy=True, torch_threads=1)
    assert resolve_mode(compose_config(["algo=ppo"]).collector, on_policy=True, torch_threads=1) == "sync"
    monkeypatch.setattr("fsc_torchrl.training.collection.available_cores", lambda: 2)
    with pytest.raises(ValueError, match="threads=2 simulator threads plus torch_threads=1"):
        simulator_threads(2, mode="async", torch_threads=1)
    assert simulator_threads(None, mode="async", torch_threads=1) == 1
    monkeypatch.setattr("fsc_torchrl.training.collection.available_cores", lambda: 1)
    with pytest.raises(ValueError, match="at least 2 cores"):
        resolve_mode(compose_config(["collector.mode=async"]).collector, on_policy=False, torch_threads=1)
    assert resolve_mode(compose_config([]).collector, on_policy=False, torch_threads=1) == "sync"  # auto


def test_a_copy_of_an_sd3_policy_acts_with_its_own_weights():
    """The simulator process gets a pickled copy of TwinActorPolicy (and its loss): it must pickle,
    and neither it nor a deep copy may read the original's parameters through a cache."""
    import pickle

    from fsc_torchrl.training import make_algorithm, specs_from_config

    cfg = compose_config(["env=pendulum", "experiment=cpu/pendulum", "algo=two_step_sd3", "features=none"])
    algorithm = make_algorithm(cfg, specs_from_config(cfg))
    obs = TensorDict(observation=torch.randn(6, 3), batch_size=[6])
    before = algorithm.policy(obs.clone())["action"]  # fills the loss's caches
    copies = [pickle.loads(pickle.dumps(algorithm.policy)), copy_for_acting(algorithm.policy, lambda c: c)[1]]
    with torch.no_grad():
        for p in algorithm.loss.actor_network_params.values(True, True):
            p.add_(0.5)
    assert not torch.allclose(algorithm.policy(obs.clone())["action"], before)
    for acting in copies:
        assert torch.equal(acting(obs.clone())["action"], before)
