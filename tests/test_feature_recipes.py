"""Producing encoders: the field store (split, resume), and a tiny collect -> pretrain run of the
recipes through their Hydra configs."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig

from fsc_torchrl.features import CheckpointError, load_encoder, read_metadata
from fsc_torchrl.features.collection import CollectionSettings
from fsc_torchrl.features.dataset import SPLIT_BLOCK, FieldStore, is_validation_episode
from fsc_torchrl.features.training import STATE_FORMAT, STATE_VERSION

ROOT = Path(__file__).resolve().parents[1]


def _recipe(name: str):
    spec = importlib.util.spec_from_file_location(f"recipe_{name}", ROOT / "recipes" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run_recipe(name: str, overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        cfg = compose(config_name=name, overrides=overrides, return_hydra_config=True)
        HydraConfig.instance().set_config(cfg)  # as @hydra.main does: resolves ${hydra:...}
        return _recipe(name).run(cfg)


def test_split_is_by_episode_fixed_by_the_seed_and_exact_per_block():
    split = [is_validation_episode(e, seed=3, val_fraction=0.2) for e in range(5 * SPLIT_BLOCK)]
    assert split == [is_validation_episode(e, seed=3, val_fraction=0.2) for e in range(5 * SPLIT_BLOCK)]
    assert all(sum(split[b * SPLIT_BLOCK:(b + 1) * SPLIT_BLOCK]) == 2 for b in range(5))
    assert split != [is_validation_episode(e, seed=4, val_fraction=0.2) for e in range(5 * SPLIT_BLOCK)]
    with pytest.raises(ValueError, match="val_fraction"):
        is_validation_episode(0, seed=0, val_fraction=1.0)


def test_store_resumes_and_refuses_other_settings(tmp_path):
    mask = np.ones((4, 3), dtype=bool)
    mask[0] = False
    store = FieldStore.create_or_resume(tmp_path, "scoop_balls", {"seed": 0}, (2, 4, 3), mask)
    frames = np.random.default_rng(0).normal(size=(5, 2, 4, 3))
    store.write_round(0, {"train": frames[:3], "val": frames[3:]})
    with pytest.raises(ValueError, match="out of order"):
        store.write_round(2, {"train": frames})
    again = FieldStore.create_or_resume(tmp_path, "scoop_balls", {"seed": 0}, (2, 4, 3), mask)
    assert again.rounds_done == 1 and again.frames("train") == 3 and again.frames("val") == 2
    np.testing.assert_array_equal(again.load("train"), frames[:3].astype(np.float16))
    np.testing.assert_array_equal(again.mask, mask)
    with pytest.raises(ValueError, match=r"other settings \(\['seed'\]"):
        FieldStore.create_or_resume(tmp_path, "scoop_balls", {"seed": 1}, (2, 4, 3), mask)
    assert not list(tmp_path.glob("**/*.tmp"))  # every write was renamed into place


def test_collection_settings_are_checked():
    with pytest.raises(ValueError, match="policy_weights"):
        CollectionSettings(policy_weights={"expert": 1.0})
    with pytest.raises(ValueError, match="frame_every"):
        CollectionSettings(frame_every=0)


def test_collect_then_pretrain_end_to_end(tmp_path, monkeypatch):
    fields = tmp_path / "fields" / "scoop_balls_small"
    collect = ["env=scoop_balls", "num_envs=2", "episodes=4", "steps_per_episode=6", "frame_every=2",
               "val_fraction=0.5", f"out_dir={fields}", "progress=false"]
    first = _run_recipe("collect_fields", collect[:2] + ["episodes=2"] + collect[3:])
    assert first["rounds"] == 1
    summary = _run_recipe("collect_fields", collect)  # resumes: only the second round is simulated
    assert summary["rounds"] == 2
    store = FieldStore.open(fields)
    assert store.field_shape == (2, 64, 64)
    splits = [s for r in store.manifest["rounds"] for s in r["splits"]]
    assert splits == ["val" if is_validation_episode(e, 0, 0.5) else "train" for e in range(4)]
    per_episode = 6 // 2 + 1  # the reset frame and every second step
    assert store.frames("train") + store.frames("val") == 4 * per_episode
    assert store.load("train").dtype == np.float16

    monkeypatch.setenv("FSC_TORCHRL_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "encoder"
    result = _run_recipe("pretrain_encoder", [
        "env=scoop_balls", f"data_root={tmp_path / 'fields'}", f"out_dir={out}", "train.steps=4",
        "train.eval_every=2", "train.batch_size=4", "model.channels=[4]", "model.latent_dim=8",
        "install=cache", "progress=false"])
    meta = read_metadata(out / "best.pt")
    assert meta["family"] == "scoop" and meta["quality"] == "small" and meta["envs"] == ["scoop_balls"]
    assert 0 < meta["val_rel_error"] and 0 < meta["mean_field_rel_error"]
    assert result["val_rel_error"] == meta["val_rel_error"]
    assert json.loads((out / "summary.json").read_text())["checkpoint"] == str(out / "best.pt")
    assert list((out / "logs").glob("*/scalars/val/rel_error.csv"))  # the CSV logger wrote the curve
    assert load_encoder(result["installed"]).latent_dim == 8
    assert not (out / "train_state.pt").exists()  # a finished run leaves its result, not its state
    pretrain = ["env=scoop_balls", f"data_root={tmp_path / 'fields'}", f"out_dir={out}", "progress=false"]
    with pytest.raises(SystemExit, match=r"holds no training state train_state.pt \(its run has finished"):
        _run_recipe("pretrain_encoder", pretrain + ["resume=true"])
    (out / "train_state.pt").write_bytes(b"not a state")  # what a run killed at a bad moment could leave
    with pytest.raises(SystemExit, match=r"unfinished training run .*resume=true continues it"):
        _run_recipe("pretrain_encoder", pretrain)  # never trained over silently
    with pytest.raises(CheckpointError, match=r"(?s)cannot read .*delete it to train from the start"):
        _run_recipe("pretrain_encoder", pretrain + ["resume=true"])
    torch.save({"format": STATE_FORMAT, "version": STATE_VERSION, "step": 3}, out / "train_state.pt")
    with pytest.raises(CheckpointError, match=r"lacks \['identity', 'model'"):
        _run_recipe("pretrain_encoder", pretrain + ["resume=true"])
    with pytest.raises(SystemExit, match="resume must be true or false"):
        _run_recipe("pretrain_encoder", pretrain + [f"resume={out}"])
