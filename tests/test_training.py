"""Training recipes: config composition, train -> checkpoint -> resume -> evaluate, interrupts,
corrupt checkpoints, and one tiny run on a benchmark env (Taichi).

Runs are tiny (a few hundred Pendulum frames, 32-32 networks) so the whole file takes about a
minute and a half on 2 cores; learning itself is checked by test_training_slow.py (slow).
"""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from fsc_torchrl.envs import ENVS
from fsc_torchrl.training import (ALGOS, CheckpointError, compose_config, load_latest, make_algorithm, resume_config,
                                  specs_from_config, train, validate_config, verify_checkpoint)
from fsc_torchrl.training.checkpoint import list_checkpoints, STATE_FILE
from fsc_torchrl.training.config import SUMMARY_FILE
from fsc_torchrl.training.loggers import read_scalar
from fsc_torchrl.training.policy_eval import evaluate
from fsc_torchrl.training.trainer import Trainer

ROOT = Path(__file__).resolve().parents[1]
# the balance shapes have balance_ball's specs (they differ only in the body)
TRAIN_ENVS = tuple(n for n in ENVS if n not in ("balance_cube", "balance_cross", "balance_octahedron")) + ("pendulum",)
# a few hundred frames of Pendulum with small networks: seconds per run
TINY = [
    "env=pendulum", "experiment=cpu/pendulum", "collector.frames_per_batch=100", "collector.total_frames=600",
    "collector.init_random_frames=200", "network.hidden=[32,32]", "target_samples=4", "optim.batch_size=32",
    "optim.utd_ratio=0.5", "replay.size=2000", "eval.episodes=1", "eval.every_frames=100000",
    "checkpoint.every_frames=200", "progress_bar=false", "plot=false", "collector.mode=sync",
]
INTERRUPT_AT = 400  # frames


def tiny(run_dir, *extra):
    return compose_config(TINY + [f"run_dir={run_dir}", *extra])


def eval_config(**values):
    cfg = OmegaConf.load(ROOT / "conf" / "evaluate.yaml")
    cfg.pop("defaults")
    cfg.pop("hydra")
    cfg.merge_with(values)
    return cfg


@pytest.fixture(autouse=True)
def _single_torch_thread():
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)  # training sets torch_threads=1 (the machine is shared)


# -- composition --------------------------------------------------------------------------------
@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize("env", TRAIN_ENVS)
def test_every_env_and_algo_composes_and_builds(env, algo):
    """The networks and loss of every env x algo pair build from the specs, no simulator made."""
    features = "none" if env == "pendulum" else "pooled"
    cfg = compose_config([f"env={env}", f"algo={algo}", f"features={features}"])
    validate_config(cfg)
    assert cfg.env_name == env and cfg.algo.name == algo
    assert cfg.choices["algo"] == algo and cfg.run_dir.startswith(f"outputs/train/{env}/{algo}/")
    specs = specs_from_config(cfg)
    algorithm = make_algorithm(cfg, specs)
    assert algorithm.name == algo
    on_policy = cfg.algo.family == "on_policy"
    assert algorithm.num_steps == (0 if on_policy else cfg.algo.num_steps)
    # and they run: one update on rows of the env's shapes moves the critic (and the actor)
    from fsc_torchrl.training.update_benchmark import on_policy_rows, random_rows

    before = algorithm.loss.state_dict()
    before = {k: v.clone() for k, v in before.items()}
    if on_policy:
        rows = on_policy_rows(algorithm, specs.observation_dim, num_rows=64)
    else:
        rows = random_rows(cfg, specs.observation_dim, specs.action_spec, algorithm.num_steps, num_rows=64,
                           following_root_keys=algorithm.following_root_keys)
    scalars = algorithm.update(rows[: min(32, len(rows))])
    assert scalars and all(torch.isfinite(torch.tensor(v)) for v in scalars.values()), scalars
    changed = {k for k, v in algorithm.loss.state_dict().items() if k in before and not torch.equal(v, before[k])}
    assert any("qvalue" in k or "critic" in k for k in changed), sorted(changed)[:5]
    assert any("actor" in k for k in changed), sorted(changed)[:5]


@pytest.mark.parametrize("env, features", [(name, "pooled") for name in TRAIN_ENVS if name != "pendulum"]
                         + [("scoop_balls", "none"), ("pendulum", "none")])
def test_specs_without_a_simulator_are_the_built_envs_specs(env, features):
    """The networks are built from ``specs_from_config`` (no Taichi fields); the env a run then
    builds, with its transforms, must have exactly those specs."""
    from fsc_torchrl.training.environment import EnvSpecs, make_env

    cfg = compose_config([f"env={env}", f"features={features}"])
    expected = specs_from_config(cfg)
    built = make_env(cfg, num_envs=2, seed=0)
    assert EnvSpecs.from_env(built, cfg.env.max_steps) == expected
    built.close()


def test_presets_and_fedg_compose():
    paper = compose_config(["experiment=paper/scoop_balls"])
    assert list(paper.network.hidden) == [400, 300] and paper.optim.batch_size == 256
    assert paper.optim.lr_actor == 3e-4 and paper.optim.gamma == 0.99 and paper.optim.tau == 0.005
    assert paper.collector.total_frames == 5_000_000 and paper.env.quality == "paper" and paper.target_samples == 50
    for name in ENVS:
        cpu = compose_config([f"experiment=cpu/{name}", "algo=td3"])
        assert cpu.env_name == name and cpu.env.quality == "small" and cpu.algo.name == "td3"
        validate_config(cpu)
    cfg = compose_config(["fedg=on", "algo=two_step_sd3"])
    algorithm = make_algorithm(cfg, specs_from_config(cfg))
    assert "guide_bit" in algorithm.loss.in_keys  # actor and critic read the guide bit


@pytest.mark.parametrize("overrides, message", [
    (["collector.total_frames=1001"], "collector.total_frames=1001"),
    (["collector.frames_per_batch=401"], "collector.frames_per_batch=401"),
    (["fedg=on", "algo=sac"], "algo='sac'"),
    (["replay.storage=tape"], "tape"),
    (["algo=sac", "exploration=pink"], "exploration=pink: algo=sac explores by sampling"),
    (["algo=ppo", "exploration=white"], "exploration=white: algo=ppo"),
    (["optim.lr_actor=abc"], "optim.lr_actor must be a positive finite number, got 'abc'"),
    (["optim.lr_critic=0"], "optim.lr_critic must be a positive finite number, got 0"),
    (["optim.gamma=1.5"], "optim.gamma must be in (0, 1], got 1.5"),
    (["optim.tau=-0.1"], "optim.tau must be in (0, 1]"),
    (["optim.utd_ratio=x"], "optim.utd_ratio must be a positive finite number, got 'x'"),
    (["optim.max_grad_norm=-1"], "optim.max_grad_norm"),
    (["algo=sac", "algo.lr_alpha=none"], "algo.lr_alpha"),
    (["optim.batch_size=many"], "optim.batch_size must be a positive integer, got 'many'"),
    (["collector.init_random_frames=abc"], "collector.init_random_frames=abc"),
    (["exploration.sigma=0"], "exploration.sigma"),
    (["collector.init_policy=expert"], "unknown collector.init_policy='expert'; valid: "),
    (["algo=ppo", "collector.init_policy=heuristic"], "collector.init_policy=heuristic: algo=ppo is on-policy"),
    (["collector.init_policy=heuristic", "collector.init_noise=-1"], "collector.init_noise=-1 must be a number >= 0"),
    (["collector.init_policy=heuristic", "collector.init_random_frames=0"], "needs collector.init_random_frames > 0"),
    (["algo.bc_weight=-1"], "algo.bc_weight must be a number >= 0 .0: off., got -1"),
    (["algo.bc_weight=0.4"], "algo.bc_weight=0.4 needs demonstrations: collector.init_policy=heuristic .got 'random'."),
    (["algo=sac", "+algo.bc_weight=0.4", "collector.init_policy=heuristic"],
     "algo.bc_weight=0.4: behaviour cloning is a term of the deterministic actors' loss"),
])
def test_bad_config_names_the_bad_value(overrides, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace("]", r"\]")):
        validate_config(compose_config(overrides))


@pytest.mark.parametrize("env, algo, features, exploration", [
    ("squeeze_double_walls", "two_step_sd3", "pooled", "pink"),
    ("pendulum", "td3", "none", "pink"),
    ("pendulum", "sac", "none", "policy"),
    ("scoop_balls", "ppo", "pooled", "policy"),
])
def test_auto_defaults_resolve_per_env_and_algo(env, algo, features, exploration):
    """features=auto and exploration=auto (the defaults) become what the env and algo can use,
    and the choices record what they became (a resumed run and the reports see the real kind)."""
    cfg = compose_config([f"env={env}", f"algo={algo}", "features.grid=2", "exploration.sigma=0.2"])
    validate_config(cfg)
    assert cfg.features.kind == cfg.choices.features == features
    assert cfg.exploration.kind == cfg.choices.exploration == exploration
    if features == "pooled":
        assert cfg.features.grid == 2  # the auto entries' overrides are kept
    if exploration == "pink":
        assert cfg.exploration.sigma == 0.2 and cfg.exploration.beta == 1.0
    specs = specs_from_config(cfg)
    make_algorithm(cfg, specs)


def test_wandb_offline_run_holds_the_runs_scalars(tmp_path, monkeypatch):
    """logger=wandb writes an offline W&B run (for `wandb sync`) beside the CSV logs, with the
    config and the logged scalars in it."""
    monkeypatch.setenv("WANDB_SILENT", "true")
    run_dir = tmp_path / "run"
    summary = train(tiny(run_dir, "algo=td3", "logger=wandb", "collector.total_frames=400", "plot=true"))
    runs = list((run_dir / "wandb").glob("offline-run-*"))
    assert len(runs) == 1, list((run_dir / "wandb").iterdir())
    records = list(runs[0].glob("run-*.wandb"))
    assert records and records[0].stat().st_size > 0
    data = records[0].read_bytes()  # protobuf records: the keys and config entries are plain strings
    for key in (b"eval/return", b"loss/qvalue", b"td3", b"utd_ratio"):
        assert key in data, key
    assert summary["frames"] == 400
    # the end of the run as media (logger.media): the learning curve and the evaluation table
    media = runs[0] / "files" / "media"
    assert list((media / "images").glob("learning_curve_*.png")), list(media.rglob("*"))
    tables = list((media / "table").glob("evaluation_*.table.json"))
    assert tables and "Reward" in tables[0].read_text()


def test_wandb_media_holds_images_tables_and_videos(tmp_path, monkeypatch):
    """RunLogger.log_media puts an image, a table and a GIF into an offline W&B run."""
    import imageio.v2 as imageio
    import matplotlib.pyplot as plt

    from fsc_torchrl.training.loggers import RunLogger

    monkeypatch.setenv("WANDB_SILENT", "true")
    plt.imsave(tmp_path / "curve.png", np.random.default_rng(0).random((8, 8, 3)))
    imageio.mimsave(tmp_path / "roll.gif", [np.full((16, 16, 3), 40 * k, np.uint8) for k in range(4)], duration=0.1)
    logger = RunLogger(OmegaConf.create({"backend": "wandb", "mode": "offline", "project": "t", "entity": None}),
                       tmp_path / "run", "media_test")
    assert logger.takes_video
    logger.log({"x": 1.0}, step=5)
    logger.log_media(5, images={"curve": tmp_path / "curve.png"}, tables={"tab": (["a", "b"], [[1, 2.5]])},
                     videos={"rollout": tmp_path / "roll.gif"})
    logger.close()
    media = next((tmp_path / "run" / "wandb").glob("offline-run-*")) / "files" / "media"
    assert list((media / "images").glob("curve_*.png"))
    assert list((media / "videos").glob("rollout_*.gif"))
    table = json.loads(next((media / "table").glob("tab_*.table.json")).read_text())
    assert table["columns"] == ["a", "b"] and table["data"] == [[1, 2.5]]


def test_features_need_a_fluid_env(tmp_path):
    cfg = compose_config(TINY + ["features=pooled", f"run_dir={tmp_path}"])
    with pytest.raises(ValueError, match="features=pooled needs the fluid_velocity field"):
        Trainer(cfg)


def test_resume_needs_a_run_with_a_checkpoint(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such run directory"):
        resume_config(tiny(tmp_path / "a", f"resume={tmp_path / 'missing'}"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no config.yaml"):
        resume_config(tiny(tmp_path / "a", f"resume={tmp_path / 'empty'}"))
    OmegaConf.save(tiny(tmp_path / "empty"), tmp_path / "empty" / "config.yaml")
    with pytest.raises(CheckpointError, match="no checkpoint"):
        resume_config(tiny(tmp_path / "a", f"resume={tmp_path / 'empty'}"))


# -- train, checkpoint, resume, evaluate ------------------------------------------------------------
def test_train_checkpoint_resume_evaluate(tmp_path):
    run_dir = tmp_path / "run"
    summary = train(tiny(run_dir, "algo=two_step_sd3"))
    assert summary["frames"] == 600 and summary["updates"] == 200  # (600 - 200) * 0.5
    assert summary["replay_size"] == 600  # every step is the first element of one row
    saved = json.loads((run_dir / SUMMARY_FILE).read_text())
    for key in ("frames", "final_eval_return", "metrics", "wall_clock_s", "env_steps_per_s"):
        assert key in saved
    assert OmegaConf.load(run_dir / "config.yaml").algo.name == "two_step_sd3"
    steps, _ = read_scalar(run_dir, "eval/return")
    assert list(steps) == [600]
    assert len(read_scalar(run_dir, "loss/qvalue")[0]) and len(read_scalar(run_dir, "q/pred_value")[0])
    assert [p.name for p in list_checkpoints(run_dir)] == ["ckpt_000000000400", "ckpt_000000000600"]  # keep 2

    # a second run into the same dir must not overwrite it
    with pytest.raises(FileExistsError, match="resume="):
        Trainer(tiny(run_dir))

    # resume with a larger budget: continues at 600 frames with the same replay contents
    overrides = ["collector.total_frames=800"]
    cfg = resume_config(tiny(run_dir, f"resume={run_dir}", *overrides), overrides)
    assert cfg.collector.total_frames == 800 and cfg.run_dir == str(run_dir)
    resumed = train(cfg)
    assert resumed["frames"] == 800 and resumed["updates"] == 300 and resumed["replay_size"] == 800
    with pytest.raises(ValueError, match="algo=two_step_sd3"):
        resume_config(tiny(run_dir, f"resume={run_dir}", "algo=td3"), ["algo=td3"])

    results = evaluate(eval_config(checkpoint=str(run_dir), episodes=2, num_envs=2, out_dir=str(tmp_path / "eval")))
    assert results["training_frames"] == 800 and results["episodes"] == 2
    assert set(results["paper_metrics"]) == {"Reward", "Length"}
    bias = results["estimation_bias"]
    assert bias["mean"] == pytest.approx(bias["q_estimate"]["mean"] - bias["mc_return"]["mean"], rel=1e-4, abs=1e-3)
    assert (tmp_path / "eval" / "results.md").read_text().count("|") > 4
    random = evaluate(eval_config(checkpoint=str(run_dir), policy="random", episodes=1, num_envs=1,
                                  out_dir=str(tmp_path / "eval_random")))
    assert random["policy"] == "random" and "estimation_bias" not in random


@pytest.mark.parametrize("algo, extra", [
    ("td3", ["exploration=ou"]), ("sd3", ["exploration=white"]), ("n_step_sd3", ["replay.storage=disk"]),
    ("2sd3", []), ("sac", []), ("sac_retrace", []), ("ppo", ["algo.epochs=2"]), ("ppo_tdlambda", ["algo.epochs=2"]),
    ("trpo", ["algo.critic_epochs=2"]),
])
def test_other_algos_noises_and_storages_train(tmp_path, algo, extra):
    from torchrl.modules import AdditiveGaussianModule, OrnsteinUhlenbeckProcessModule

    from fsc_torchrl.modules import PinkNoiseModule
    from fsc_torchrl.objectives import (FastClipPPOLoss, FastSACLoss, FastTD3Loss, SACRetraceLoss, SD3Loss, TRPOLoss,
                                        TwoStepSD3Loss)

    run_dir = tmp_path / algo
    trainer = Trainer(tiny(run_dir, f"algo={algo}", "collector.total_frames=400", *extra))
    # the overrides took effect (an ignored one would still train to a finite return)
    loss_class = {"td3": FastTD3Loss, "sd3": SD3Loss, "n_step_sd3": TwoStepSD3Loss, "2sd3": TwoStepSD3Loss,
                  "sac": FastSACLoss, "sac_retrace": SACRetraceLoss, "ppo": FastClipPPOLoss,
                  "ppo_tdlambda": FastClipPPOLoss, "trpo": TRPOLoss}[algo]
    assert type(trainer.algorithm.loss) is loss_class
    assert trainer.algorithm.num_steps == {"td3": 1, "sd3": 1, "n_step_sd3": 3, "2sd3": 2, "sac": 1, "sac_retrace": 4,
                                           "ppo": 0, "ppo_tdlambda": 0, "trpo": 0}[algo]
    noise_class = {"td3": OrnsteinUhlenbeckProcessModule, "sd3": AdditiveGaussianModule,
                   "n_step_sd3": PinkNoiseModule, "2sd3": PinkNoiseModule}.get(algo)
    assert (trainer.noise is None) if noise_class is None else isinstance(trainer.noise, noise_class)
    summary = trainer.run()
    assert summary["frames"] == 400 and summary["updates"] > 0
    if algo in ("ppo", "ppo_tdlambda"):  # epochs x minibatches of each 100-frame batch (minibatch 64: 2 per pass)
        assert summary["updates"] == 4 * 2 * 2
    if algo == "trpo":  # one natural-gradient step per 100-frame batch
        assert summary["updates"] == 4
    assert summary["replay_size"] == (0 if trainer.algorithm.on_policy else 400)
    assert torch.isfinite(torch.tensor(summary["final_eval_return"]))
    if "replay.storage=disk" in extra:
        assert any((run_dir / "replay" / "task").rglob("*.memmap"))  # LazyMemmapStorage's files
        longer = ["collector.total_frames=500"]
        resumed = train(resume_config(tiny(run_dir, f"resume={run_dir}", *longer), longer))
        assert resumed["frames"] == 500 and resumed["replay_size"] == 500


def test_ppo_tdlambda_uses_torchrls_td_lambda_estimator_which_equals_gae_at_equal_lambda():
    """algo=ppo_tdlambda's advantages are TorchRL's TDLambdaEstimator's (lambda-returns minus V);
    on one batch they equal GAE's at the same lambda, so only td_lambda sets the two apart."""
    from tensordict import TensorDict
    from torchrl.objectives.value import GAE, TDLambdaEstimator

    cfg = compose_config(["env=pendulum", "algo=ppo_tdlambda", "features=none"])
    algorithm = make_algorithm(cfg, specs_from_config(cfg))
    assert isinstance(algorithm.advantage, TDLambdaEstimator) and algorithm.name == "ppo_tdlambda"
    assert float(algorithm.advantage.lmbda) == pytest.approx(cfg.algo.td_lambda)
    g = torch.Generator().manual_seed(0)
    done = torch.zeros(3, 7, 1, dtype=torch.bool)
    done[0, 3] = True  # one termination inside a row
    states = torch.randn(3, 8, 3, generator=g)  # consecutive states: next.observation[t] = observation[t + 1]
    batch = TensorDict({"observation": states[:, :-1],
                        "next": {"observation": states[:, 1:], "reward": torch.randn(3, 7, 1, generator=g),
                                 "done": done, "terminated": done.clone()}}, [3, 7], names=[None, "time"])
    critic = algorithm.loss.critic_network
    tdl = TDLambdaEstimator(gamma=0.9, lmbda=0.7, value_network=critic)(batch.clone())
    gae = GAE(gamma=0.9, lmbda=0.7, value_network=critic, average_gae=False)(batch.clone())
    torch.testing.assert_close(tdl["advantage"], gae["advantage"], rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(tdl["value_target"], gae["value_target"], rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="unknown algo.advantage 'vtrace'"):
        make_algorithm(compose_config(["env=pendulum", "algo=ppo", "features=none", "algo.advantage=vtrace"]),
                       specs_from_config(cfg))


def test_missing_tensorboard_is_a_clear_error(tmp_path):
    try:
        import torch.utils.tensorboard  # noqa: F401
        pytest.skip("tensorboard is installed")
    except ImportError:
        pass
    with pytest.raises(ImportError, match="pip install tensorboard"):
        Trainer(tiny(tmp_path / "tb", "logger=tensorboard"))


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_and_resumed_run_matches_an_uninterrupted_one(tmp_path, signum):
    full = train(tiny(tmp_path / "full", "collector.total_frames=800"))

    kept = {}

    def interrupt(trainer):
        if trainer.counters.frames == INTERRUPT_AT:
            kept["obs"] = trainer.buffers["task"][: len(trainer.buffers["task"])]["observation"].clone()
            kept["pending"] = trainer.builder.pending
            # what the checkpoint must bring back: weights, optimiser moments, every RNG stream
            kept["loss"] = {k: v.clone() for k, v in trainer.algorithm.loss.state_dict().items()}
            kept["optim"] = {k: _clone_state(o.state_dict()) for k, o in trainer.algorithm.optimizers.items()}
            kept["updates"] = trainer.algorithm.num_updates
            kept["torch_rng"] = torch.get_rng_state()
            kept["generators"] = {k: g.get_state() for k, g in trainer._generators().items()}
            kept["noise"] = _clone_state(trainer.noise.state_dict())
            os.kill(os.getpid(), signum)  # handled by the trainer: checkpoint, then stop

    part = train(tiny(tmp_path / "part", "collector.total_frames=800"), on_batch=interrupt)
    assert part["interrupted"] and part["frames"] == INTERRUPT_AT
    assert list_checkpoints(tmp_path / "part")[-1].name == f"ckpt_{INTERRUPT_AT:012d}"

    cfg = resume_config(tiny(tmp_path / "part", f"resume={tmp_path / 'part'}"))
    trainer = Trainer(cfg)
    assert trainer.counters.frames == INTERRUPT_AT
    restored = trainer.algorithm.loss.state_dict()
    assert restored.keys() == kept["loss"].keys()
    for key, value in kept["loss"].items():
        assert torch.equal(restored[key], value), key
    for name, state in kept["optim"].items():
        _assert_same_state(trainer.algorithm.optimizers[name].state_dict(), state, f"optimizer {name}")
    assert trainer.algorithm.num_updates == kept["updates"] > 0
    assert torch.equal(torch.get_rng_state(), kept["torch_rng"])
    generators = {k: g.get_state() for k, g in trainer._generators().items()}
    assert generators.keys() == kept["generators"].keys() and generators
    for key, state in kept["generators"].items():
        assert torch.equal(generators[key], state), key
    _assert_same_state(trainer.noise.state_dict(), kept["noise"], "noise")
    buffer = trainer.buffers["task"]
    # the same rows, plus the pending ones the builder completes (the envs restart their episodes)
    assert len(buffer) == len(kept["obs"]) + kept["pending"]
    assert torch.equal(buffer[: len(kept["obs"])]["observation"], kept["obs"])
    resumed = trainer.run()
    for key in ("frames", "updates", "replay_size"):
        assert resumed[key] == full[key], key
    assert not resumed["interrupted"]
    steps, _ = read_scalar(tmp_path / "part", "train/updates")
    assert list(steps) == list(range(100, 801, 100))  # one entry per batch, none lost or repeated


def _clone_state(state):
    if isinstance(state, torch.Tensor):
        return state.clone()
    if isinstance(state, dict):
        return {k: _clone_state(v) for k, v in state.items()}
    if isinstance(state, (list, tuple)):
        return type(state)(_clone_state(v) for v in state)
    return state


def _assert_same_state(actual, expected, where):
    if isinstance(expected, torch.Tensor):
        assert torch.equal(actual, expected), where
    elif isinstance(expected, dict):
        assert actual.keys() == expected.keys(), where
        for k in expected:
            _assert_same_state(actual[k], expected[k], f"{where}.{k}")
    elif isinstance(expected, (list, tuple)):
        assert len(actual) == len(expected), where
        for i, (a, e) in enumerate(zip(actual, expected)):
            _assert_same_state(a, e, f"{where}[{i}]")
    else:
        assert actual == expected, where


def test_a_second_signal_stops_at_once():
    """The first SIGINT/SIGTERM asks for a checkpoint and a clean stop; a second one stops now."""
    from fsc_torchrl.training.interrupt import StopRequest

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with StopRequest() as stop:
        os.kill(os.getpid(), signal.SIGTERM)
        assert stop.requested and stop.signal_name == "SIGTERM"
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before  # the previous handlers are back


def test_a_run_dir_takes_one_trainer_at_a_time(tmp_path):
    """A second trainer on a run_dir in use (the same command started twice, or a resume of a
    run still going) is refused before it writes anything; the lock goes with the run's end, and
    the next trainer clears a half-written checkpoint a killed writer left."""
    from fsc_torchrl.training.run_lock import LOCK_FILE, RunDirInUse, RunDirLock

    run_dir = tmp_path / "run"
    first = Trainer(tiny(run_dir))
    logs_before = sorted(p.relative_to(run_dir) for p in run_dir.rglob("*"))
    with pytest.raises(RunDirInUse, match=f"in use by another training process \\(pid {os.getpid()}\\)"):
        Trainer(tiny(run_dir))
    assert sorted(p.relative_to(run_dir) for p in run_dir.rglob("*")) == logs_before  # nothing written
    summary = first.run()
    steps, _ = read_scalar(run_dir, "train/updates")
    assert list(steps) == list(range(100, 601, 100))
    assert sum(1 for _ in open(run_dir / "logs" / "scalars" / "train" / "updates.csv")) == 6  # one row per batch
    RunDirLock(run_dir).release()  # released by the end of run()
    partial = run_dir / "checkpoints" / "ckpt_000000000700.12345.tmp"  # a killed writer's leftover
    partial.mkdir()
    (partial / "state.pt").write_bytes(b"half")
    resumed = train(resume_config(tiny(run_dir, f"resume={run_dir}", "collector.total_frames=800"),
                                  ["collector.total_frames=800"]))
    assert summary["frames"] == 600 and resumed["frames"] == 800
    assert not partial.exists()
    assert (run_dir / LOCK_FILE).is_file()


def test_truncated_checkpoint_is_detected_and_the_previous_one_kept(tmp_path, caplog):
    run_dir = tmp_path / "run"
    train(tiny(run_dir, "collector.total_frames=400", "algo=td3"))
    older, newest = list_checkpoints(run_dir)
    state = newest / STATE_FILE
    state.write_bytes(state.read_bytes()[: state.stat().st_size // 2])
    with pytest.raises(CheckpointError, match="state.pt has .* bytes"):
        verify_checkpoint(newest)
    path, loaded = load_latest(run_dir)
    assert path == older and loaded["counters"]["frames"] == 200
    assert "skipping corrupt checkpoint" in caplog.text
    assert older.exists() and newest.exists()  # nothing is deleted by a failed load
    updates_log = run_dir / "logs" / "scalars" / "train" / "updates.csv"
    assert sum(1 for _ in open(updates_log)) == 4  # logged up to 400 frames, the lost checkpoint's
    summary = train(resume_config(tiny(run_dir, f"resume={run_dir}")))
    assert summary["frames"] == 400 and summary["updates"] == 100
    # the resume dropped the lines past its checkpoint (200 frames), then logged 300 and 400 again
    assert [line.split(",")[0] for line in open(updates_log)] == ["100", "200", "300", "400"]


def test_recipes_train_evaluate_report(tmp_path):
    """The Hydra entry points, as a user runs them (from another folder: nothing is written into the
    checkout, Hydra's own output folders included)."""
    run_dir = tmp_path / "recipe_run"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run([sys.executable, str(ROOT / "recipes" / "train.py"), *TINY, "collector.total_frames=300", "plot=true",
                    f"run_dir={run_dir}"], cwd=tmp_path, env=env, check=True, capture_output=True)
    assert (run_dir / "learning_curve.png").stat().st_size > 0
    out = subprocess.run([sys.executable, str(ROOT / "recipes" / "evaluate.py"), f"checkpoint={run_dir}", "episodes=1", "num_envs=1",
                          f"out_dir={tmp_path / 'eval'}"], cwd=tmp_path, env=env, check=True, capture_output=True, text=True)
    assert "| Reward | Length | Q bias |" in out.stdout
    report = tmp_path / "report"
    subprocess.run([sys.executable, str(ROOT / "recipes" / "report.py"), f"runs=[{tmp_path}/recipe_*]", f"out_dir={report}"],
                   cwd=tmp_path, env=env, check=True, capture_output=True)
    assert (report / "convergence_pendulum.png").stat().st_size > 0
    assert "two_step_sd3" in (report / "comparison.md").read_text()


# -- a benchmark env ---------------------------------------------------------------------------------
def test_tiny_scoop_run_with_fedg_and_baselines(tmp_path):
    """Two batches of scoop_balls (small) through the whole pipeline; then the heuristic
    with a GIF, and the clear error of an encoder evaluated at another quality."""
    run_dir = tmp_path / "scoop"
    cfg = compose_config([
        "env=scoop_balls", "algo=two_step_sd3", "features=pooled", "env.max_steps=10",
        "collector.num_envs=2", "collector.frames_per_batch=20", "collector.total_frames=40",
        "collector.init_random_frames=20", "network.hidden=[32,32]", "target_samples=4", "optim.batch_size=16",
        "optim.utd_ratio=0.5", "eval.episodes=2", "eval.num_envs=2", "eval.every_frames=1000",
        "checkpoint.every_frames=1000", "fast_compile=true", "progress_bar=false", "plot=false", f"run_dir={run_dir}",
    ])
    summary = train(cfg)
    assert summary["frames"] == 40 and summary["updates"] == 10
    assert "balls_in_spoon" in summary["metrics"] and "#Balls" in summary["paper_metrics"]
    assert summary["replay_size"] == 40

    heuristic = evaluate(eval_config(policy="heuristic", env_name="scoop_balls", episodes=2, num_envs=2,
                                     env={"quality": None, "max_steps": 10}, video_width=64, fast_compile=True,
                                     out_dir=str(tmp_path / "heuristic")))
    assert set(heuristic["paper_metrics"]) == {"#Balls", "Reward"}
    assert (tmp_path / "heuristic" / "rollout.gif").stat().st_size > 0

    encoder = OmegaConf.merge(cfg, {"features": {"kind": "encoder", "checkpoint": None, "scale": 0.1, "concat": True,
                                                 "drop_field": False}})
    from fsc_torchrl.training import make_env

    with pytest.raises(ValueError, match="features=none or pooled"):
        make_env(encoder, num_envs=1, seed=0, quality="paper")


def test_resolution_transfer_keeps_the_field_grid_and_writes_one_row_per_resolution(tmp_path):
    """Fig. 9's transfer: the shipped scoop_balls controller (trained at 64^2) evaluated with the
    simulation at 64^2 and 96^2; the field it reads stays 64^2, transfer.md has a row for each."""
    import json

    from fsc_torchrl.training.policy_eval import evaluate_transfer

    cfg = eval_config(policy="pretrained", env_name="scoop_balls", episodes=1, num_envs=1,
                      env={"quality": None, "max_steps": 5}, video=False, fast_compile=True,
                      resolutions=[1, 1.5], out_dir=str(tmp_path / "transfer"))
    transfer = evaluate_transfer(cfg)
    assert list(transfer["resolutions"]) == ["1", "1.5"]
    assert [v["grid"] for v in transfer["resolutions"].values()] == [64, 96]
    text = (tmp_path / "transfer" / "transfer.md").read_text()
    assert "| 64² (×1) |" in text and "| 96² (×1.5) |" in text
    one = json.loads((tmp_path / "transfer" / "resolution_1.5" / "results.json").read_text())
    assert one["env_overrides"]["resolution"] == 1.5 and one["training_quality"] == "small"
    from fsc_torchrl.envs import make_env as make_benchmark_env

    env = make_benchmark_env("scoop_balls", num_envs=1, resolution=1.5)  # what the evaluation ran
    assert env.layout.domain.res == (96, 96) and tuple(env.reset()["fluid_velocity"].shape) == (1, 2, 64, 64)
    with pytest.raises(ValueError, match="env 'balance_ball' has no option 'resolution'"):
        evaluate(eval_config(policy="random", env_name="balance_ball", episodes=1, num_envs=1,
                             env={"quality": None, "resolution": 2.0}, video=False, out_dir=str(tmp_path / "3d")))


# -- FEDG ----------------------------------------------------------------------------------------------
def assert_fedg_routing(trainer, summary, frames):
    """FEDG's replay routing after a run: every row in D with guide bit 0; the rows whose state lies
    outside Omega also in D_Omega, with guide bit 1 and the sub-goal reward. Returns (D, D_Omega, in Omega)."""
    from fsc_torchrl.training.trainer import GUIDE_BUFFER, TASK_BUFFER

    task, guide = trainer.buffers[TASK_BUFFER][:], trainer.buffers[GUIDE_BUFFER][:]
    assert len(task) == frames and summary["replay_size"] == len(task) + len(guide)
    in_omega = task["subgoal_reward"].reshape(-1) != 0
    assert len(guide) == int((~in_omega).sum())
    assert (task["guide_bit"] == 0).all() and (guide["guide_bit"] == 1).all()
    assert (guide["subgoal_reward"] == 0).all()  # D_Omega: states outside Omega only
    torch.testing.assert_close(guide["next", "reward"], guide["next", "subgoal_reward"].reshape(guide["next", "reward"].shape))
    return task, guide, in_omega


def test_fedg_through_the_trainer_on_a_task_with_a_subgoal(tmp_path):
    """fedg=on on the sanity task with a sub-goal region (Pendulum, pole within 0.5 rad of upright):
    every row goes to D with guide bit 0, the rows whose state lies outside Omega also to D_Omega
    with guide bit 1 and the sub-goal reward, and the batches mix both."""
    trainer = Trainer(tiny(tmp_path / "run", "env=pendulum_subgoal", "fedg=on", "algo=two_step_sd3"))
    assert trainer.specs.has_subgoal_reward
    summary = trainer.run()
    assert summary["frames"] == 600 and summary["updates"] == 200
    task, guide, in_omega = assert_fedg_routing(trainer, summary, frames=600)
    assert 0 < in_omega.sum() < len(task)  # random swings visit Omega, and leave it
    assert set(guide["next", "reward"].unique().tolist()) <= {0.0, torch.tensor(0.05).item()}
    mixed = trainer.sampler.sample(32)
    assert len(mixed) == 32 and int(mixed["guide_bit"].sum()) == 16  # fedg.ratio 1:1
    trainer.sampler.batch_per_buffer = True  # the authors' 2 x batch_size rows per update
    both = trainer.sampler.sample(32)
    assert len(both) == 64 and int(both["guide_bit"].sum()) == 32


@pytest.mark.parametrize("baseline", ["cl", "reward_merge"])
def test_curriculum_and_reward_merge_relabel_what_the_updates_see(tmp_path, baseline):
    """fedg=cl trains on r_Omega for the first 25% of the frames and on r afterwards; fedg=reward_merge
    on r + r_Omega throughout (Fig. 13's baselines): checked on the rows each update receives."""
    total = 1600  # the switch at 400 frames, after learning starts (300)
    trainer = Trainer(tiny(tmp_path / "run", "env=pendulum_subgoal", f"fedg={baseline}", "algo=td3",
                           f"collector.total_frames={total}"))
    assert trainer.selector is None and trainer.router is None  # no guide policy, one buffer
    seen = []
    update = trainer.algorithm.update

    def recording(rows):
        seen.append((trainer.counters.frames, rows["next", "reward"].clone(),
                     rows["next", "subgoal_reward"].reshape(rows["next", "reward"].shape).clone()))
        return update(rows)

    trainer.algorithm.update = recording
    summary = trainer.run()
    assert summary["frames"] == total and seen
    stored = trainer.buffers["task"][:]
    task_rewards = set(stored["next", "reward"].reshape(-1).tolist())
    for frames, reward, subgoal in seen:
        if baseline == "cl" and frames < 0.25 * total:
            torch.testing.assert_close(reward, subgoal)  # the low-level reward
        elif baseline == "cl":
            assert set(reward.reshape(-1).tolist()) <= task_rewards  # the task reward, as stored
        else:
            assert not set(reward.reshape(-1).tolist()) <= {0.0, 0.05}
    if baseline == "cl":
        assert min(f for f, *_ in seen) < 0.25 * total <= max(f for f, *_ in seen)  # both phases ran
    else:  # r + 1 x r_Omega: rows in Omega carry the task reward plus 0.05
        rows = trainer.sampler.sample(64)
        merged = trainer.reward_baseline(rows, 0)
        torch.testing.assert_close(merged["next", "reward"], rows["next", "reward"] + rows["next", "subgoal_reward"].reshape(
            rows["next", "reward"].shape))
    assert (stored["next", "reward"] <= 0).all()  # the buffer keeps Pendulum's own rewards


def test_reward_baselines_need_a_subgoal_and_no_guide(tmp_path):
    with pytest.raises(ValueError, match="fedg.baseline=curriculum needs a task with a sub-goal region"):
        Trainer(tiny(tmp_path / "a", "env=pendulum", "fedg=cl"))
    cfg = tiny(tmp_path / "b", "env=pendulum_subgoal", "fedg=cl", "fedg.enabled=true")
    with pytest.raises(ValueError, match="needs fedg.enabled=false"):
        validate_config(cfg)
    with pytest.raises(ValueError, match="unknown fedg.baseline 'bonus'"):
        validate_config(tiny(tmp_path / "c", "fedg=cl", "fedg.baseline=bonus"))


def test_fedg_on_a_task_without_a_subgoal_names_the_env(tmp_path):
    with pytest.raises(ValueError, match="env 'pendulum' defines none"):
        Trainer(tiny(tmp_path / "run", "fedg=on"))


# -- baselines and shipped controllers ------------------------------------------------------------
def test_exported_controller_acts_like_its_checkpoint(tmp_path, monkeypatch):
    from fsc_torchrl.training import controllers
    from fsc_torchrl.training.agent import load_agent
    from tensordict import TensorDict

    run_dir = tmp_path / "run"
    train(tiny(run_dir, "algo=two_step_sd3", "collector.total_frames=400"))
    path = controllers.export_controller(run_dir, "pendulum", directory=tmp_path / "shipped", info={"note": "test"})
    assert controllers.available_controllers(tmp_path / "shipped") == ["pendulum"]
    # no target networks in the file: it is smaller than the checkpoint's loss
    payload = torch.load(path, weights_only=False)
    assert not any(k.startswith("target_") for k in payload["loss"]) and payload["info"] == {"note": "test"}
    shipped = controllers.load_controller("pendulum", directory=tmp_path / "shipped")
    agent = load_agent(run_dir)
    obs = TensorDict(observation=torch.randn(5, 3), batch_size=[5])
    assert torch.equal(shipped.policy(obs.clone())["action"], agent.policy(obs.clone())["action"])
    with pytest.raises(ValueError, match="no pretrained controller 'scoop'"):
        controllers.load_controller("scoop", directory=tmp_path / "shipped")

    monkeypatch.setattr(controllers, "CONTROLLERS_DIR", tmp_path / "shipped")
    results = evaluate(eval_config(policy="pretrained", env_name="pendulum", episodes=2, num_envs=2,
                                   out_dir=str(tmp_path / "eval")))
    assert results["policy"] == "pretrained" and results["episodes"] == 2 and len(results["per_episode"]["return"]) == 2
    assert results["label"].startswith("pretrained two_step_sd3")


def test_baselines_are_merged_and_drawn(tmp_path):
    from fsc_torchrl.training.baselines import load_baselines, update_baselines
    from fsc_torchrl.training.plots import plot_learning_curve

    path = tmp_path / "baselines.json"
    update_baselines([("scoop_balls", "small", "random", {"mean": 1.0, "std": 2.0, "se": 0.25, "episodes": 64})], path)
    update_baselines([("scoop_balls", "small", "heuristic", {"mean": 5.0, "std": 2.0, "se": 0.25, "episodes": 64})], path)
    assert set(load_baselines("scoop_balls", "small", path)) == {"random", "heuristic"}
    assert load_baselines("scoop_balls", "paper", path) == {} and load_baselines("pendulum", None, path) == {}
    run_dir = tmp_path / "run"
    train(tiny(run_dir, "algo=td3", "collector.total_frames=200"))
    out = plot_learning_curve(run_dir, tmp_path / "curve.png", baselines=load_baselines("scoop_balls", "small", path))
    assert out.stat().st_size > 0


def test_shipped_baselines_cover_every_task():
    from fsc_torchrl.training.baselines import load_baselines

    for name in ENVS:
        entry = load_baselines(name, "small")
        assert {"random", "heuristic"} <= set(entry), name
        for value in entry.values():
            assert value["episodes"] >= 32 and value["se"] == pytest.approx(value["std"] / value["episodes"] ** 0.5)


def test_report_pools_evaluation_episodes_beside_the_baselines(tmp_path, monkeypatch):
    from fsc_torchrl.training import comparison

    runs = []
    for seed in (0, 1):
        run_dir = tmp_path / f"seed{seed}"
        train(tiny(run_dir, "algo=td3", "collector.total_frames=200", f"seed={seed}"))
        (run_dir / "evaluation").mkdir()
        returns = [1.0, 3.0] if seed == 0 else [5.0, 7.0]
        paper = {"Reward": {"mean": sum(returns) / 2, "std": 1.0}}  # each seed's episodes: mean ± 1
        (run_dir / "evaluation" / "results.json").write_text(json.dumps({"per_episode": {"return": returns},
                                                                         "paper_metrics": paper}))
        runs.append(run_dir)
    monkeypatch.setattr(comparison, "load_baselines",
                        lambda env, quality: {"random": {"mean": -1.0, "std": 2.0, "se": 0.5, "episodes": 16}})
    report = comparison.write_report(comparison.load_runs(runs), tmp_path / "report")
    pooled = report["table"]["pendulum"]["td3"]["columns"][comparison.POOLED]
    assert pooled["mean"] == pytest.approx(4.0) and pooled["episodes"] == 4
    assert pooled["std"] == pytest.approx(torch.tensor([1.0, 3.0, 5.0, 7.0]).std(unbiased=False).item() / 2)
    # mean ± std over seeds and episodes (the paper's protocol) from each seed's mean and std
    every = report["table"]["pendulum"]["td3"]["columns"][comparison.ALL_EPISODES.format(column="Reward")]
    assert every["mean"] == pytest.approx(4.0)
    assert every["std"] == pytest.approx(torch.tensor([1.0, 3.0, 5.0, 7.0]).std(unbiased=False).item())
    # (4 - (-1)) / sqrt(se² + 0.5²), se = std of the four episodes / 2
    se = torch.tensor([1.0, 3.0, 5.0, 7.0]).std(unbiased=False).item() / 2
    above = report["table"]["pendulum"]["td3"]["columns"][comparison.ABOVE_RANDOM]
    assert above["mean"] == pytest.approx(5.0 / (se ** 2 + 0.25) ** 0.5)
    text = (tmp_path / "report" / "comparison.md").read_text()
    assert "| random (16 episodes) |" in text and "-1.00 ± 0.50" in text.replace("−", "-")
    assert f"{above['mean']:.2f}" in text and comparison.ABOVE_RANDOM in text

    # another evaluation folder of the same runs gives the pooled column instead
    for run_dir in runs:
        (run_dir / "evaluation_more").mkdir()
        (run_dir / "evaluation_more" / "results.json").write_text(json.dumps(
            {"per_episode": {"return": [10.0, 12.0, 14.0]}, "paper_metrics": {"Reward": {"mean": 12.0, "std": 1.0}}}))
    report = comparison.write_report(comparison.load_runs(runs, evaluation="evaluation_more"), tmp_path / "more")
    pooled = report["table"]["pendulum"]["td3"]["columns"][comparison.POOLED]
    assert pooled["mean"] == pytest.approx(12.0) and pooled["episodes"] == 6
    assert "(3 episodes per seed" in (tmp_path / "more" / "comparison.md").read_text()
    with pytest.raises(ValueError, match="evaluation must name a folder inside each run directory, got '../x'"):
        comparison.load_runs(runs, evaluation="../x")
    with pytest.raises(ValueError, match="no spread"):
        comparison.above_random({"mean": 1.0, "std": 0.0}, {"mean": 0.0, "se": 0.0})


SHIPPED_CONTROLLERS = ("squeeze_double_walls", "squeeze_single_wall", "squeeze_target_balls", "scoop_balls", "scoop_target_balls",
                       "balance_ball", "transport_x")
#: those a 4-episode check can tell from random actions; the scoop tasks' cannot: one episode scores
#: 0, 1 or 2 balls (per-episode std 90-190 around means of 50-190, docs/results/cpu_500k/README.md)
CLEARLY_ABOVE_RANDOM = ("squeeze_double_walls", "squeeze_single_wall", "squeeze_target_balls", "balance_ball",
                        "transport_x")


def test_shipped_controllers_rebuild_and_act_on_their_task():
    """Every controller in the package rebuilds from its file for the task it is named after and
    acts inside the action box of that task's env."""
    from fsc_torchrl.sim import init_taichi
    from fsc_torchrl.training.controllers import available_controllers, load_controller
    from fsc_torchrl.training.environment import make_env
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    assert set(SHIPPED_CONTROLLERS) <= set(available_controllers())
    init_taichi("cpu")
    for name in available_controllers():
        agent = load_controller(name)
        assert agent.cfg.env_name == name
        env = make_env(agent.cfg, num_envs=1, seed=5)
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            action = agent.policy(env.reset())["action"]
        env.close()
        assert action.shape == env.action_spec.shape and torch.isfinite(action).all(), name
        assert env.action_spec.is_in(action), name


@pytest.mark.slow
@pytest.mark.parametrize("name", CLEARLY_ABOVE_RANDOM)
def test_shipped_controller_beats_random_actions(name):
    """Over 4 fresh episodes a shipped controller scores above the random-actions baseline of its
    task by more than that baseline's standard error (an untrained or broken file would not)."""
    from fsc_torchrl.sim import init_taichi
    from fsc_torchrl.training import run_episodes
    from fsc_torchrl.training.baselines import load_baselines
    from fsc_torchrl.training.controllers import load_controller
    from fsc_torchrl.training.environment import make_env

    init_taichi("cpu")
    agent = load_controller(name)
    env = make_env(agent.cfg, num_envs=4, seed=777)
    result = run_episodes(env, agent.policy, 4, max_steps=int(agent.cfg.env.max_steps))
    env.close()
    random_actions = load_baselines(name, agent.cfg.env.quality)["random"]
    print(f"\n{name}: shipped controller {result.returns.tolist()}, random actions {random_actions['mean']:.1f}")
    assert result.returns.mean() > random_actions["mean"] + random_actions["se"], (name, result.returns)


def test_heuristic_warm_up_needs_a_task_with_a_scripted_controller(tmp_path):
    with pytest.raises(ValueError, match="collector.init_policy=heuristic: env 'pendulum' has no scripted controller"):
        Trainer(tiny(tmp_path, "collector.init_policy=heuristic"))
    assert not list(tmp_path.glob("**/*.csv"))  # refused before anything ran


def test_noisy_heuristic_adds_seeded_noise_inside_the_action_box():
    from torchrl.data import Bounded
    from tensordict import TensorDict
    from fsc_torchrl.training.warmup import NoisyHeuristic

    spec = Bounded(-1.0, 1.0, shape=(64, 2))
    scripted = lambda td: td.set("action", torch.full((64, 2), 0.9))  # noqa: E731
    assert (NoisyHeuristic(scripted, spec, 0.0, seed=1)(TensorDict({}, [64]))["action"] == 0.9).all()
    noisy = [NoisyHeuristic(scripted, spec, 0.5, seed=1)(TensorDict({}, [64]))["action"] for _ in range(2)]
    assert torch.equal(noisy[0], noisy[1])  # the seed fixes the noise
    inside = noisy[0][noisy[0] < 1.0]
    assert (noisy[0] >= -1.0).all() and (noisy[0] <= 1.0).all()
    assert 0.3 < (noisy[0] == 1.0).float().mean() < 0.55  # P(0.9 + N(0, 0.5^2) > 1) = 0.42: clipped to the box
    assert 0.3 < (0.9 - inside).std() < 0.6 and (inside != 0.9).all()
    with pytest.raises(ValueError, match="collector.init_noise=-0.1"):
        NoisyHeuristic(scripted, spec, -0.1, seed=1)


def test_rows_carry_no_demonstration_flag_without_cloning(tmp_path):
    """A run without algo.bc_weight stores its rows as before, with no demonstration flag."""
    from fsc_torchrl.objectives.behaviour_cloning import DEMONSTRATION_KEY

    trainer = Trainer(tiny(tmp_path / "run", "collector.total_frames=300"))
    trainer.run()
    assert trainer.replay_size() == 300 and DEMONSTRATION_KEY not in trainer.buffers["task"][:300].keys()


def test_heuristic_warm_up_fills_the_first_replay_rows(tmp_path):
    """collector.init_policy=heuristic: the warm-up's frames are the task's scripted actions
    (squeeze's heuristic pushes its walls at full acceleration: components of exactly +-1, which
    uniform random actions never give); they are counted and stored like other frames, and the
    updates start after them. With algo.bc_weight > 0 exactly those rows are flagged as
    demonstrations, and the actor's updates clone them."""
    from fsc_torchrl.sim import init_taichi

    init_taichi("cpu")
    cfg = compose_config([
        "env=squeeze_double_walls", "experiment=cpu/squeeze_double_walls", "collector.mode=sync", "collector.num_envs=2",
        "collector.frames_per_batch=20", "collector.init_random_frames=40", "collector.total_frames=60",
        "collector.init_policy=heuristic", "collector.init_noise=0", "algo.bc_weight=0.4",
        "algo.bc_q_filter=false",  # every flagged row is cloned: bc_fraction is the flagged share of a batch
        "network.hidden=[16,16]", "optim.batch_size=8",
        "env.max_steps=30", "eval.episodes=1", "eval.num_envs=1", "eval.every_frames=100000", "checkpoint.every_frames=100000",
        "progress_bar=false", "plot=false", f"run_dir={tmp_path}"])
    trainer = Trainer(cfg)
    trainer.run()
    assert trainer.counters.frames == 60 and trainer.replay_size() == 60
    assert trainer.counters.updates == int((60 - 40) * float(cfg.optim.utd_ratio))
    warm_up = trainer.buffers["task"][:40]["action"]
    full = (warm_up.abs() == 1.0).float().mean().item()
    assert full > 0.1, warm_up
    flags = trainer.buffers["task"][:60]["demonstration"]
    assert flags[:40].all() and not flags[40:].any()
    # the actor's updates read the flags: from replays where 40 of 40..60 rows are flagged
    cloned = [float(line.split(",")[1]) for line in open(next(tmp_path.glob("**/actor/bc_fraction.csv")))]
    assert cloned and all(0.3 < f <= 1.0 for f in cloned), cloned
    # the stored rows are the frames of the warm-up collector of the run's seed, every one of them
    from fsc_torchrl.training.collection import session_seed
    from fsc_torchrl.training.warmup import heuristic_warmup_collector

    collector = heuristic_warmup_collector(cfg, frames=40, frames_per_batch=20, seed=session_seed(int(cfg.seed), 0))
    expected = torch.cat([batch["action"].reshape(-1, 2) for batch in collector])
    collector.shutdown(close_env=True)
    assert sorted(map(tuple, warm_up.tolist())) == sorted(map(tuple, expected.tolist()))
