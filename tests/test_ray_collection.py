"""Collection on Ray (``collector=ray``): workers act with the trained weights of one learner batch
ago whatever their speed, a learner batch is one share of every worker, a dead worker is reported
and its batch never counted, a run resumed after losing a worker counts frames and updates as an
uninterrupted local run, and settings that cannot hold are refused before Ray starts."""

import os
import sys
from pathlib import Path

import pytest
import ray
import torch
from tensordict.nn import TensorDictModule

from countdown_env import CountdownEnv
from fsc_torchrl.training import compose_config, train, validate_config
from fsc_torchrl.training.collection import copy_for_acting
from fsc_torchrl.training.ray_collection import (RAY_WORKER_NICENESS_VAR, WorkerLost, make_ray_collector,
                                                 random_frames_of_workers, require_ray, worker_seeds)

from test_collection import Gain, resume_counts_like
from test_training import TINY as TINY_SYNC
from test_training import assert_fedg_routing

TINY = [o for o in TINY_SYNC if not o.startswith("collector.mode=")]
# two workers of 50 frames: learner batches of 100 frames, as TINY's local batches
TINY_RAY = TINY + ["collector=ray", "collector.workers=2", "collector.frames_per_batch=50"]


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray instance for the module; its workers import this folder's helpers."""
    tests = str(Path(__file__).parent)
    path = os.pathsep.join([tests, *[p for p in sys.path if p]])
    with pytest.MonkeyPatch.context() as patch:
        # the workers at the test process's priority, as ensure_ray starts them: at Ray's default
        # 15 nice levels down they starved beside the other pytest-xdist worker (22 s -> 130 s)
        patch.setenv(RAY_WORKER_NICENESS_VAR, "0")
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
                 runtime_env={"env_vars": {"PYTHONPATH": path}})
        yield
        ray.shutdown()


def make_countdown_env():
    return CountdownEnv(num_envs=2)


def ray_collector_cfg(workers=2):
    return compose_config(["env=pendulum", "collector=ray", f"collector.workers={workers}"]).collector


def gain_collector(total_frames, workers=2):
    trained = TensorDictModule(Gain(), in_keys=["observation"], out_keys=["action"])
    acting = [copy_for_acting(trained, lambda c: c)[0] for _ in range(workers)]
    collector = make_ray_collector(collector_cfg=ray_collector_cfg(workers), env_factories=[make_countdown_env] * workers,
                                   acting_policies=acting, trained_policy=trained, frames_per_batch=20 * workers // 2,
                                   total_frames=total_frames, random_frames=0)
    return collector, trained


def test_ray_workers_act_with_the_weights_of_one_learner_batch_ago_and_a_dead_one_is_reported(local_ray):
    collector, trained = gain_collector(total_frames=200)
    seen, shapes = [], []
    try:
        iterator = iter(collector)
        for _ in range(4):
            batch = next(iterator)
            seen.append(batch["action"].flatten().unique().tolist())
            shapes.append(tuple(batch.shape))
            with torch.no_grad():  # the learner's update of this batch
                trained.module.gain.add_(1.0)
        ray.kill(collector.remote_collectors[1], no_restart=True)  # its next batch is already requested
        with pytest.raises(WorkerLost, match="worker 1 of 2 died") as lost:
            next(iterator)
    finally:
        collector.shutdown()
    # batch b was collected with the weights after the updates of batches < b - 1, on every worker
    assert seen == [[0.0], [0.0], [1.0], [2.0]]
    assert shapes == [(4, 5)] * 4  # 2 workers x 2 envs, 10 frames from each worker
    assert lost.value.worker == 1
    assert collector.collected_frames == 80  # the batch the dead worker was part of is not counted


def test_a_worker_that_died_after_delivering_its_batch_is_reported_by_the_weight_push(local_ray):
    collector, _ = gain_collector(total_frames=200)
    try:
        ray.kill(collector.remote_collectors[1], no_restart=True)
        with pytest.raises(WorkerLost, match="worker 1 of 2 died") as lost:
            collector._push_weights()  # what the schedule does once the batch of every worker is in
    finally:
        collector.shutdown()
    assert lost.value.worker == 1


@pytest.mark.slow
def test_ray_run_resumed_after_a_lost_worker_counts_like_a_local_run(local_ray, tmp_path):
    local = train(compose_config(TINY + ["collector.mode=sync", f"run_dir={tmp_path / 'local'}"]))

    def lose_a_worker(trainer):
        if trainer.counters.frames == 400:
            ray.kill(trainer.collector.remote_collectors[1], no_restart=True)

    run_dir = tmp_path / "ray"
    with pytest.raises(WorkerLost, match=f"at 400 frames: continue with resume={run_dir}"):
        train(compose_config(TINY_RAY + [f"run_dir={run_dir}"]), on_batch=lose_a_worker)
    resumed = resume_counts_like(TINY_RAY, run_dir, local, mode="ray")
    assert resumed["replay_size"] == resumed["frames"]  # every frame stored once
    assert resumed["collector_mode"] == "ray" and resumed["collector_workers"] == 2
    assert resumed["policy_lag_frames"] == 100 and resumed["frames_per_s"] > 0


def test_local_ray_workers_simulate_at_the_learners_priority():
    """Ray starts workers 15 nice levels down; ours are the simulators the learner waits for."""
    import subprocess

    code = ("import os, ray\n"
            "from fsc_torchrl.training import compose_config\n"
            "from fsc_torchrl.training.ray_collection import ensure_ray\n"
            "ensure_ray(compose_config(['env=pendulum', 'collector=ray']).collector)\n"
            "print('nice', os.nice(0), ray.get(ray.remote(lambda: os.nice(0)).remote()))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         env={k: v for k, v in os.environ.items() if k != "RAY_worker_niceness"})
    assert out.returncode == 0, out.stderr[-2000:]
    driver, worker = out.stdout.split("nice")[-1].split()
    assert worker == driver, out.stdout


def test_worker_seeds_keep_worker_0_and_part_the_others():
    assert worker_seeds(7, 1) == [7]
    seeds = worker_seeds(7, 3)
    assert seeds[0] == 7 and len(set(seeds)) == 3 and seeds == worker_seeds(7, 3)


def test_ray_settings_that_cannot_hold_are_refused_by_the_config_check(monkeypatch):
    def check(overrides, match):
        with pytest.raises((ValueError, ImportError), match=match):
            validate_config(compose_config(["env=pendulum", "experiment=cpu/pendulum", "collector=ray", *overrides]))

    check(["collector.workers=0"], "collector.workers must be a positive integer, got 0")
    check(["algo=ppo"], "collector=ray needs an off-policy algo: algo=ppo")
    # cpu/pendulum: 4000 frames, 1000 random, 200 per worker: a learner batch of 3 x 200 = 600
    check(["collector.workers=3"], r"collector.total_frames=4000 must be a multiple of a learner batch.*= 600 frames")
    assert random_frames_of_workers(1000, 400) == 1200 and random_frames_of_workers(800, 400) == 800  # whole batches
    check(["collector.backend=spark"], "unknown collector.backend 'spark'")
    monkeypatch.setattr("fsc_torchrl.training.collection.available_cores", lambda: 2)
    check(["collector.workers=2", "collector.cpus_per_worker=2"],
          "collector.workers=2 x collector.cpus_per_worker=2 simulator threads exceed the 2 cores")
    # on a cluster the workers bring their own cores: four workers of 250 frames (batches of 1 000) are fine
    validate_config(compose_config(["env=pendulum", "experiment=cpu/pendulum", "collector=ray", "collector.workers=4",
                                    "collector.address=auto", "collector.frames_per_batch=250"]))
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ImportError, match=r"pip install -e '.\[ray\]'"):
        require_ray()


@pytest.mark.slow
def test_two_ray_workers_train_a_fluid_task_at_small_quality(local_ray, tmp_path):
    """scoop_balls at small quality on two workers (each with its own Taichi runtime): every
    learner batch holds both workers' envs, frames and updates are counted once. The warm-up
    (one learner batch) is the task's heuristic, which runs in this process first, on one batched
    env of num_envs envs: the same counts. (Random warm-up frames collected by the workers are
    checked on pendulum, in the lost-worker test above: that path does not depend on the task.)"""
    summary = train(compose_config([
        "collector.init_policy=heuristic", "env=scoop_balls", "algo=two_step_sd3", "features=pooled", "env.quality=small", "env.max_steps=10",
        "collector=ray", "collector.workers=2", "collector.num_envs=2", "collector.frames_per_batch=20",
        "collector.total_frames=80", "collector.init_random_frames=40", "network.hidden=[32,32]", "target_samples=4",
        "optim.batch_size=16", "optim.utd_ratio=0.5", "eval.episodes=2", "eval.num_envs=2", "eval.every_frames=1000",
        "checkpoint.every_frames=1000", "fast_compile=true", "progress_bar=false", "plot=false",
        f"run_dir={tmp_path / 'scoop'}"]))
    assert summary["collector_mode"] == "ray" and summary["collector_workers"] == 2
    assert summary["frames"] == 80 and summary["replay_size"] == 80 and summary["updates"] == 20
    assert summary["episodes"] == 8  # 4 envs (2 per worker, or 2 in the warm-up), 10-step episodes, 80 frames
    assert summary["sim_s"] > 0 and torch.isfinite(torch.tensor(summary["final_eval_return"]))


@pytest.mark.slow
def test_fedg_on_ray_workers_fills_both_buffers_with_the_guides_rows(local_ray, tmp_path):
    """fedg=on with collector=ray: each worker's acting policy carries its own guide selector, and
    the learner routes the workers' rows as a local run does: every row to D with guide bit 0, the
    rows outside Omega also to D_Omega with guide bit 1 and the sub-goal reward."""
    from fsc_torchrl.training.trainer import Trainer

    trainer = Trainer(compose_config(TINY_RAY + ["env=pendulum_subgoal", "fedg=on", "algo=two_step_sd3",
                                                 "fedg.guide_prob=0.5", f"run_dir={tmp_path / 'run'}"]))
    summary = trainer.run()
    assert summary["collector_mode"] == "ray" and summary["frames"] == 600 and summary["updates"] == 200
    task, guide, _ = assert_fedg_routing(trainer, summary, frames=600)
    assert len(guide) > 0
    # the guide acted on the workers: after the random warm-up, some rows were collected under it, some not
    active = task["guide_active"].reshape(-1)
    assert 0 < int(active.sum()) < len(active)
