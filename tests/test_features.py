"""Fluid features: autoencoder shapes, checkpoints, the boundary mask, axis order, pretrained
encoders, the TorchRL transforms on a real env and the pooled baseline."""

import json
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from fsc_torchrl.envs import make_env
from fsc_torchrl.features import (
    PAPER_FIELD_SHAPES, AutoencoderConfig, CheckpointError, FieldAutoencoder, FluidFeatures, PooledVelocity,
    boundary_mask, env_field_geometry, load_autoencoder, load_encoder, make_autoencoder, make_features,
    pool_field, read_metadata, save_autoencoder,
)
from fsc_torchrl.features import pretrained
from fsc_torchrl.features.training import TrainSettings, read_train_state, relative_error, train_autoencoder
from fsc_torchrl.sim import Domain

CONF = Path(__file__).resolve().parents[1] / "conf"


def _trained_bn(ae: FieldAutoencoder) -> FieldAutoencoder:
    """Move the BatchNorm statistics off their defaults, so a round trip has something to lose."""
    ae.train()
    with torch.no_grad():
        ae(torch.randn(6, *ae.field_shape))
    return ae.eval()


# -- the network --------------------------------------------------------------------------------
@pytest.mark.parametrize("shape, latent", [
    ((2, 128, 128), 128),  # paper 2D
    ((2, 64, 64), 128),  # small 2D
    ((2, 21, 12), 128),  # odd, non-square
    ((3, 80, 48, 32), 64),  # paper 3D
    ((3, 20, 12, 8), 64),  # small 3D
])
def test_encoder_decoder_shapes(shape, latent):
    ae = make_autoencoder(shape).eval()
    x = torch.randn(3, *shape)
    z = ae.encode(x)
    assert z.shape == (3, latent)
    assert ae.decode(z).shape == (3, *shape)
    assert ae.encode(x.reshape(1, 3, *shape)).shape == (1, 3, latent)  # any leading batch dims
    with pytest.raises(ValueError, match="expected fields"):
        ae.encode(torch.randn(3, *shape[:-1], shape[-1] + 1))


def test_paper_sizes_follow_the_reference():
    ae2 = FieldAutoencoder(AutoencoderConfig(PAPER_FIELD_SHAPES[2]))
    ae3 = FieldAutoencoder(AutoencoderConfig(PAPER_FIELD_SHAPES[3]))
    assert (ae2.latent_dim, ae3.latent_dim) == (128, 64)
    assert ae3.config.channels == (16, 32, 32, 32) and max(ae3.coarse_shape[1:]) <= 4  # the reference's stack
    assert ae2.coarse_shape == (64, 8, 8)  # 2D: wider and stopping at 8x8 (measured better)
    reference = FieldAutoencoder(AutoencoderConfig(PAPER_FIELD_SHAPES[2], channels=(16, 32, 32, 32), min_size=4))
    assert reference.coarse_shape[1:] == (4, 4)  # 128 -> 64 -> 32 -> 16 -> 8 -> 4 as the reference's stack
    with pytest.raises(ValueError, match="field_shape"):
        AutoencoderConfig((2, 64))


def test_normalisation_is_per_channel():
    ae = make_autoencoder((2, 2, 3))
    ae.set_normalization(scale=torch.tensor([1.0, 10.0]))
    x = ae.normalize(torch.ones(1, 2, 2, 3))
    assert torch.equal(x[0, 0], torch.ones(2, 3)) and torch.allclose(x[0, 1], torch.full((2, 3), 0.1))
    with pytest.raises(ValueError, match="scale"):
        ae.set_normalization(scale=torch.tensor([1.0, 0.0]))


# -- checkpoints --------------------------------------------------------------------------------
@pytest.mark.parametrize("shape", [(2, 24, 16), (3, 12, 8, 6)])
def test_save_load_round_trip_is_exact(tmp_path, shape):
    mask = torch.rand(shape[1:], generator=torch.Generator().manual_seed(0)) > 0.2
    ae = _trained_bn(FieldAutoencoder(AutoencoderConfig(shape, latent_dim=8), mask=mask,
                                      scale=torch.linspace(0.5, 2.0, shape[0])))
    # torch.__version__ is a str subclass: it must be stored as a plain str, or weights-only loading fails
    path = save_autoencoder(ae, tmp_path / "ae.pt", {"val_rel_error": 0.5, "torch": torch.__version__})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ae.pt"]  # the temporary file was renamed
    payload = torch.load(path, weights_only=True)  # plain data: no pickled module
    json.dumps(payload["config"]) and json.dumps(payload["metadata"])
    loaded = load_autoencoder(path)
    x, z = torch.randn(4, *shape), torch.randn(4, 8)
    assert torch.equal(loaded.encode(x), ae.encode(x))
    assert torch.equal(loaded.decode(z), ae.decode(z))
    assert torch.equal(loaded.mask, ae.mask) and torch.equal(loaded.scale, ae.scale)
    assert loaded.metadata == read_metadata(path) == {"val_rel_error": 0.5, "torch": str(torch.__version__)}


def test_metadata_must_be_json(tmp_path):
    with pytest.raises(ValueError, match="JSON"):
        save_autoencoder(make_autoencoder((2, 8, 8)), tmp_path / "ae.pt", {"scale": torch.ones(2)})
    assert not list(tmp_path.iterdir())


def test_bad_checkpoints_give_clear_errors(tmp_path):
    good = save_autoencoder(make_autoencoder((2, 8, 8), latent_dim=4), tmp_path / "good.pt")
    data = good.read_bytes()
    (tmp_path / "truncated.pt").write_bytes(data[: len(data) // 2])
    (tmp_path / "garbage.pt").write_bytes(bytes(range(256)) * 8)
    for name in ("truncated.pt", "garbage.pt"):
        with pytest.raises(CheckpointError, match="corrupted or truncated") as err:
            load_autoencoder(tmp_path / name)
        assert name in str(err.value) and "pretrain_encoder" in str(err.value)
    torch.save({"weights": torch.ones(2)}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="not an encoder checkpoint"):
        load_autoencoder(tmp_path / "other.pt")
    payload = torch.load(good, weights_only=True)
    payload["config"]["latent_dim"] = 5  # weights of another architecture
    torch.save(payload, tmp_path / "mismatch.pt")
    with pytest.raises(CheckpointError, match="do not match"):
        load_autoencoder(tmp_path / "mismatch.pt")
    with pytest.raises(FileNotFoundError):
        load_autoencoder(tmp_path / "missing.pt")


# -- boundary mask ------------------------------------------------------------------------------
def test_boundary_mask_from_the_domain():
    # 32 x 16 cells, walls 3 cells in: particles are held 2 cells in, the splat reaches 1.5 cells
    mask = boundary_mask(Domain((1.0, 0.5), dx=1 / 32))
    assert mask.shape == (32, 16)  # axes x, y
    assert not mask[[0, -1]].any() and not mask[:, [0, -1]].any()
    assert mask[1:-1, 1:-1].all()
    # squeeze at paper quality: walls 6 cells in -> 4 empty cells per side (the reference masks 4 of 128)
    shape, mask = env_field_geometry("squeeze_double_walls", "paper")
    assert shape == (2, 128, 128)
    assert not mask[:4].any() and mask[4, 4:-4].all() and not mask[:, -4:].any()


def test_mask_zeros_the_boundary():
    mask = torch.zeros(16, 12, dtype=torch.bool)
    mask[2:-2, 1:-3] = True
    ae = make_autoencoder((2, 16, 12), latent_dim=8).eval()
    ae.set_normalization(mask=mask)
    x = torch.randn(5, 2, 16, 12)
    noisy = x.clone()
    noisy[..., ~mask] = 100.0  # whatever lies outside the tank is ignored ...
    assert torch.equal(ae.encode(noisy), ae.encode(x))
    out = ae.decode(torch.randn(5, 8))
    assert (out[..., ~mask] == 0).all()  # ... and never reconstructed
    assert (out[..., mask] != 0).any()


# -- axis order ---------------------------------------------------------------------------------
def _axis_fields(n: int, grid, axis: int, gen) -> torch.Tensor:
    """Fields [n, 2, X, Y] whose two components are sinusoids along ``axis`` (0: x, 1: y) only."""
    coord = torch.arange(grid[axis], dtype=torch.float32) / grid[axis]
    phase = torch.rand(n, 2, 1, generator=gen) * 2 * torch.pi
    amp = 0.5 + torch.rand(n, 2, 1, generator=gen)
    wave = amp * torch.sin(2 * torch.pi * coord + phase)  # [n, 2, grid[axis]]
    return wave[..., :, None].expand(n, 2, *grid) if axis == 0 else wave[..., None, :].expand(n, 2, *grid)


def _variation(field: torch.Tensor, axis: int) -> float:
    """Mean variance of ``field`` [n, C, X, Y] along spatial ``axis`` (0: x, 1: y)."""
    return float(field.var(dim=2 + axis).mean())


def test_reconstruction_keeps_the_axes():
    # a short training on fields that vary along x only or y only (non-square grid: a transposed
    # or reshaped layout anywhere in the pipeline would put the variation on the wrong axis)
    grid, gen = (12, 8), torch.Generator().manual_seed(0)
    fields = torch.cat([_axis_fields(256, grid, 0, gen), _axis_fields(256, grid, 1, gen)])
    val_x, val_y = _axis_fields(64, grid, 0, gen), _axis_fields(64, grid, 1, gen)
    torch.manual_seed(0)
    ae = FieldAutoencoder(AutoencoderConfig((2, *grid), latent_dim=8, channels=(8,), min_size=6))
    best = train_autoencoder(ae, fields, torch.cat([val_x, val_y]),
                             TrainSettings(steps=300, batch_size=32, lr=1e-2, eval_every=300))
    assert best["val_rel_error"] < 0.5 * best["mean_field_rel_error"]
    with torch.no_grad():
        rx, ry = ae(val_x), ae(val_y)
    assert _variation(rx, 0) > 0.1 and _variation(ry, 1) > 0.1  # the waves are reconstructed ...
    assert _variation(rx, 1) < 0.05 * _variation(rx, 0)  # ... along x only
    assert _variation(ry, 0) < 0.05 * _variation(ry, 1)  # ... along y only
    assert relative_error(ae, val_x) < 0.5 and relative_error(ae, val_y) < 0.5


class _Killed(Exception):
    """Stands for the process being killed in the middle of a run."""


def _resumable_case(seed: int):
    grid, gen = (12, 8), torch.Generator().manual_seed(0)
    fields, val = _axis_fields(64, grid, 0, gen), _axis_fields(16, grid, 1, gen)
    torch.manual_seed(seed)  # the weights a fresh process would start from
    ae = FieldAutoencoder(AutoencoderConfig((2, *grid), latent_dim=4, channels=(4,), min_size=6))
    return ae, fields, val


def test_a_killed_training_resumed_from_its_state_ends_as_an_uninterrupted_one(tmp_path):
    settings = TrainSettings(steps=6, batch_size=8, lr=1e-2, eval_every=2, checkpoint_every=2)
    ae, fields, val = _resumable_case(seed=0)
    whole = train_autoencoder(ae, fields, val, settings, state_path=tmp_path / "whole.pt")
    assert read_train_state(tmp_path / "whole.pt")["step"] == 6

    def kill_at_step_4(name, value, step):
        if step == 4:  # after step 4's update, before its state is written: step 2's is on disk
            raise _Killed

    path = tmp_path / "state.pt"
    first, _, _ = _resumable_case(seed=0)
    with pytest.raises(_Killed):
        train_autoencoder(first, fields, val, settings, log=kill_at_step_4, state_path=path)
    assert read_train_state(path)["step"] == 2
    logged = []
    again, _, _ = _resumable_case(seed=1)  # other initial weights: the state's must replace them
    resumed = train_autoencoder(again, fields, val, settings, log=lambda k, v, step: logged.append((k, step)),
                                state_path=path)
    assert {step for _, step in logged} == {0, 4, 6}  # the baseline, then only the steps after the state
    assert {k: v for k, v in resumed.items() if k != "train_seconds"} == \
        {k: v for k, v in whole.items() if k != "train_seconds"}
    for (name, a), b in zip(ae.state_dict().items(), again.state_dict().values()):
        assert torch.equal(a, b), name
    with pytest.raises(ValueError, match=r"settings.lr: saved 0.01, now 0.02"):
        train_autoencoder(_resumable_case(seed=0)[0], fields, val,
                          TrainSettings(steps=6, batch_size=8, lr=2e-2, eval_every=2), state_path=path)
    with pytest.raises(ValueError, match=r"train_frames: saved 64, now 63"):
        train_autoencoder(_resumable_case(seed=0)[0], fields[:63], val, settings, state_path=path)
    path.write_bytes(b"not a state")
    with pytest.raises(CheckpointError, match="delete it to train from the start"):
        train_autoencoder(_resumable_case(seed=0)[0], fields, val, settings, state_path=path)


# -- pooled baseline ----------------------------------------------------------------------------
def test_pooled_baseline_on_a_hand_built_field():
    field = torch.arange(2 * 4 * 6, dtype=torch.float32).reshape(1, 2, 4, 6)  # [B, C, X=4, Y=6]
    expected = torch.tensor([[field[0, c, 2 * i: 2 * i + 2, 2 * j: 2 * j + 2].mean()
                              for c in range(2) for i in range(2) for j in range(3)]])
    assert torch.equal(pool_field(field, (2, 3)), expected)  # order: channel, then x, then y
    t = PooledVelocity((2, 3), concat=True, scale=0.5)
    td = t(TensorDict({"fluid_velocity": field, "observation": torch.ones(1, 3)}, [1]))
    assert torch.equal(td["fluid_features"], 0.5 * expected)
    assert torch.equal(td["observation"], torch.cat([torch.ones(1, 3), 0.5 * expected], -1))
    assert pool_field(torch.ones(2, 5, 3, 8, 6, 4), (2, 2, 2)).shape == (2, 5, 24)  # leading dims, 3D
    with pytest.raises(ValueError, match="grid"):
        PooledVelocity(0)


# -- pretrained encoders ------------------------------------------------------------------------
def test_load_encoder_names_and_missing_checkpoints(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match=r"unknown encoder 'stir'.*scoop.*squeeze"):
        load_encoder("stir")
    with pytest.raises(ValueError, match="unknown quality"):
        load_encoder("scoop", quality="huge")
    monkeypatch.setattr(pretrained, "PACKAGE_DIR", tmp_path / "package")
    monkeypatch.setenv(pretrained.CACHE_ENV_VAR, str(tmp_path / "cache"))
    with pytest.raises(FileNotFoundError, match="squeeze.*paper") as err:
        load_encoder("squeeze", quality="paper")
    assert "recipes/collect_fields.py env=squeeze_double_walls env.quality=paper" in str(err.value)
    assert "recipes/pretrain_encoder.py" in str(err.value)
    # a locally trained encoder in the cache is found by family and by env name
    ae = _trained_bn(make_autoencoder((2, 16, 16), latent_dim=4))
    save_autoencoder(ae, tmp_path / "cache" / "encoders" / "squeeze_paper.pt")
    x = torch.randn(2, 2, 16, 16)
    for name in ("squeeze", "squeeze_single_wall"):
        assert torch.equal(load_encoder(name, quality="paper").encode(x), ae.encode(x))


SHIPPED_ENCODERS = [("scoop", "scoop_balls", "small"), ("scoop", "scoop_balls", "paper"),
                    ("squeeze", "squeeze_double_walls", "small"), ("squeeze", "squeeze_double_walls", "paper"),
                    ("balance", "balance_ball", "small")]  # 3D: [3, 40, 24, 16]


def test_shipped_encoder_list_is_the_package_folder():
    shipped = sorted(p.name for p in pretrained.PACKAGE_DIR.glob(f"*{pretrained.CHECKPOINT_SUFFIX}"))
    assert shipped == sorted(pretrained.checkpoint_name(f, q) for f, _, q in SHIPPED_ENCODERS)


@pytest.mark.parametrize("family, env_name, quality", SHIPPED_ENCODERS)
def test_shipped_encoders(family, env_name, quality):
    ae = load_encoder(family, quality=quality)
    shape, mask = env_field_geometry(env_name, quality)
    assert ae.field_shape == shape and torch.equal(ae.mask, torch.from_numpy(mask))
    meta = ae.metadata
    assert meta["family"] == family and meta["quality"] == quality
    assert meta["val_rel_error"] < meta["mean_field_rel_error"]  # better than predicting the mean flow
    assert ae.encode(torch.zeros(2, *shape)).shape == (2, ae.latent_dim)
    assert not any(p.requires_grad for p in FluidFeatures(ae).encoder.parameters())


# -- the transforms on a real env ---------------------------------------------------------------
@pytest.fixture(scope="module")
def scoop_env():
    return make_env("scoop_balls", num_envs=2, seed=0, quality="small")


@pytest.fixture(scope="module")
def small_encoder():
    return _trained_bn(make_autoencoder((2, 64, 64), latent_dim=16))


def test_env_fluid_stays_inside_the_mask(scoop_env):
    _, mask = env_field_geometry("scoop_balls", "small")
    scoop_env.set_seed(0)
    td = scoop_env.reset()
    actions = torch.rand(4, 2, 3, generator=torch.Generator().manual_seed(0)) * 2 - 1
    for action in actions:
        td = scoop_env.step(td.set("action", action))["next"]
        assert (td["fluid_velocity"][..., ~torch.from_numpy(mask)] == 0).all()
    assert td["fluid_velocity"].abs().sum() > 0


@pytest.mark.parametrize("concat", [False, True])
def test_fluid_features_specs_and_reset(scoop_env, small_encoder, concat):
    obs_dim = scoop_env.observation_spec["observation"].shape[-1]
    env = TransformedEnv(scoop_env, FluidFeatures(small_encoder, concat=concat, scale=0.1))
    check_env_specs(env, seed=0)
    assert env.observation_spec["fluid_features"].shape == (2, 16)
    assert env.observation_spec["observation"].shape == (2, obs_dim + (16 if concat else 0))
    td = env.reset()  # reset applies the transform too
    expected = 0.1 * small_encoder.encode(td["fluid_velocity"])
    torch.testing.assert_close(td["fluid_features"], expected)
    if concat:
        torch.testing.assert_close(td["observation"][:, obs_dim:], expected)
    nxt = env.rand_step(td)["next"]
    torch.testing.assert_close(nxt["fluid_features"], 0.1 * small_encoder.encode(nxt["fluid_velocity"]))
    # partial reset as a collector does it: every row is the encoding of its own field
    part = env.reset(nxt.clone().set("_reset", torch.tensor([[True], [False]])))
    torch.testing.assert_close(part["fluid_features"], 0.1 * small_encoder.encode(part["fluid_velocity"]))
    assert not part["fluid_features"].requires_grad
    env.train()
    assert not env.transform.encoder.training  # frozen: train mode does not reach the encoder


def test_pooled_and_factory_on_the_env(scoop_env, small_encoder, tmp_path):
    pooled = make_features("pooled", "scoop_balls", "small", grid=4, scale=0.1)
    env = TransformedEnv(scoop_env, pooled)
    check_env_specs(env, seed=0)
    td = env.reset()
    torch.testing.assert_close(td["fluid_features"], 0.1 * pool_field(td["fluid_velocity"], (4, 4)))
    assert make_features("none", "scoop_balls") is None
    with pytest.raises(ValueError, match="unknown feature kind 'pca'"):
        make_features("pca", "scoop_balls")
    path = save_autoencoder(small_encoder, tmp_path / "enc.pt")
    dropped = TransformedEnv(scoop_env, make_features("encoder", checkpoint=str(path), drop_field=True))
    check_env_specs(dropped, seed=0)
    assert "fluid_velocity" not in dropped.observation_spec.keys()
    assert dropped.observation_spec["observation"].shape[-1] == scoop_env.observation_spec["observation"].shape[-1] + 16


@pytest.mark.parametrize("kind", ["encoder", "pooled", "none"])
def test_feature_configs_build_transforms(kind, tmp_path, small_encoder):
    options = OmegaConf.to_container(OmegaConf.load(CONF / "features" / f"{kind}.yaml"))
    assert options.pop("kind") == kind
    if kind == "encoder":  # the shipped default needs the pretrained encoder; point at a test one
        options["checkpoint"] = str(save_autoencoder(small_encoder, tmp_path / "enc.pt"))
    transform = make_features(kind, "scoop_balls", "small", **options)
    assert (transform is None) == (kind == "none")
