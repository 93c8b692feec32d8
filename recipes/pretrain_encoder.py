"""Train the fluid-velocity autoencoder of a task family (config: conf/pretrain_encoder.yaml).

    python recipes/pretrain_encoder.py env=scoop_balls env.quality=small \
        data_envs=[scoop_balls,scoop_target_balls] train.steps=2000 [device=cuda] [install=cache]

Reads the field stores written by recipes/collect_fields.py, trains with MSE and Adam, logs
train/validation errors (torchrl CSVLogger by default; ``logger.backend=wandb`` for an offline
W&B run) and saves the best checkpoint by validation error as ``<out_dir>/best.pt``, with the
held-out relative error and the mean-field baseline's in its metadata (and ``summary.json``).
``install=cache`` (or ``package``) copies it to where :func:`fsc_torchrl.features.load_encoder`
finds it. Every ``train.checkpoint_every`` steps the whole training state goes to
``<out_dir>/train_state.pt`` (removed when the run has finished); ``resume=true`` continues a run
that was stopped, with the weights an uninterrupted run would reach.
"""

import json
import shutil
import sys
import time
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

INSTALL_TARGETS = ("cache", "package")
LOGGER_BACKENDS = ("csv", "wandb", "none")
STATE_FILE = "train_state.pt"  # the resumable training state, in out_dir


def _device(name: str):
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise SystemExit(f"device={name!r} but torch sees no CUDA device")
    return name


def _logger(cfg: DictConfig, out_dir: Path, exp_name: str):
    from torchrl.record.loggers import get_logger

    backend = cfg.logger.backend
    if backend not in LOGGER_BACKENDS:
        raise SystemExit(f"unknown logger.backend {backend!r}; valid: {list(LOGGER_BACKENDS)}")
    if backend == "none":
        return None
    kwargs = {}
    if backend == "wandb":
        # the run goes under out_dir/logs (get_logger passes it as log_dir)
        kwargs["wandb_kwargs"] = {"offline": bool(cfg.logger.offline), "project": cfg.logger.project}
    return get_logger(backend, str(out_dir / "logs"), exp_name, **kwargs)


def _load_frames(stores, split: str, cap):
    import numpy as np
    import torch

    return torch.from_numpy(np.concatenate([s.load(split, cap) for s in stores]))


def run(cfg: DictConfig) -> dict:
    import numpy as np
    import torch

    from fsc_torchrl.features.autoencoder import AutoencoderConfig, FieldAutoencoder
    from fsc_torchrl.features.checkpoint import save_autoencoder
    from fsc_torchrl.features.dataset import FieldStore
    from fsc_torchrl.features.pretrained import PACKAGE_DIR, cache_dir, checkpoint_name, family_of
    from fsc_torchrl.features.training import TrainSettings, channel_scale, train_autoencoder

    name = HydraConfig.get().runtime.choices["env"]
    quality = cfg.env.quality
    family = family_of(name)
    data_envs = list(cfg.data_envs) if cfg.data_envs else [name]
    wrong = [e for e in data_envs if family_of(e) != family]
    if wrong:
        raise SystemExit(f"data_envs {wrong} are not of task family {family!r} (env={name})")
    if cfg.install not in (None,) + INSTALL_TARGETS:
        raise SystemExit(f"unknown install target {cfg.install!r}; valid: null, {list(INSTALL_TARGETS)}")
    if not isinstance(cfg.resume, bool):
        raise SystemExit(f"resume must be true or false (the run it continues is out_dir's), got {cfg.resume!r}")
    if cfg.threads:
        torch.set_num_threads(int(cfg.threads))
    device = _device(cfg.device)

    # before the (large) data is read: a wrong resume= fails at once
    out_dir = Path(cfg.out_dir or f"outputs/encoders/{family}_{quality}")
    state_path = out_dir / STATE_FILE
    if state_path.exists() and not cfg.resume:
        raise SystemExit(f"{out_dir} holds the state of an unfinished training run ({state_path}): "
                         f"resume=true continues it; delete the file to start over")
    if cfg.resume and not state_path.exists():
        done = " (its run has finished: summary.json)" if (out_dir / "summary.json").exists() else ""
        raise SystemExit(f"resume=true but {out_dir} holds no training state {STATE_FILE}{done}")
    stores = [FieldStore.open(Path(cfg.data_root) / f"{e}_{quality}") for e in data_envs]
    shapes = {s.field_shape for s in stores}
    if len(shapes) != 1 or any(not np.array_equal(s.mask, stores[0].mask) for s in stores):
        raise SystemExit(f"the stores {[str(s.root) for s in stores]} have different field shapes or masks: {shapes}")
    train = _load_frames(stores, "train", cfg.max_train_frames)
    val = _load_frames(stores, "val", cfg.max_val_frames)
    mask = torch.from_numpy(stores[0].mask)
    print(f"{family}/{quality}: {len(train)} train and {len(val)} validation frames of {stores[0].field_shape} "
          f"from {data_envs}", flush=True)

    model_cfg = AutoencoderConfig(field_shape=stores[0].field_shape,
                                  **{k: (tuple(v) if isinstance(v, list) else v)
                                     for k, v in OmegaConf.to_container(cfg.model).items()})
    model = FieldAutoencoder(model_cfg, mask=mask, scale=channel_scale(train, mask))
    settings = TrainSettings(device=device, **OmegaConf.to_container(cfg.train))
    out_dir.mkdir(parents=True, exist_ok=True)
    exp_name = f"{family}_{quality}_{time.strftime('%Y%m%d-%H%M%S')}"
    logger = _logger(cfg, out_dir, exp_name)
    if logger is not None:
        # the recipe's own options (a composed config may also carry Hydra's node)
        logger.log_hparams({k: (OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v)
                            for k, v in cfg.items() if k != "hydra"})
    base_meta = {
        "family": family, "quality": quality, "envs": data_envs, "field_shape": list(model.field_shape),
        "train_frames": len(train), "val_frames": len(val), "scale": model.scale.tolist(),
        "train": settings.to_dict(), "stores": [str(s.root) for s in stores], "torch": str(torch.__version__),
        "command": " ".join(["python", "recipes/pretrain_encoder.py"] + sys.argv[1:]),
    }
    best_path = out_dir / "best.pt"

    def on_best(m, metrics):
        save_autoencoder(m, best_path, {**base_meta, **metrics, "created": time.strftime("%Y-%m-%dT%H:%M:%S")})

    log = (lambda k, v, step: logger.log_scalar(k, v, step=step)) if logger is not None else None
    best = train_autoencoder(model, train, val, settings, log=log, on_best=on_best, progress=cfg.progress,
                             state_path=state_path)
    summary = {**base_meta, **best, "checkpoint": str(best_path), "checkpoint_bytes": best_path.stat().st_size}
    if cfg.install:
        target_dir = cache_dir() if cfg.install == "cache" else PACKAGE_DIR
        target = target_dir / checkpoint_name(family, quality)
        target_dir.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(f".{target.name}.tmp")
        shutil.copyfile(best_path, tmp)
        tmp.replace(target)  # atomic: load_encoder never sees a partial copy
        summary["installed"] = str(target)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1))
    state_path.unlink()  # finished: best.pt and summary.json are the run's result
    print(f"best: step {best['step']}, held-out relative error {best['val_rel_error']:.4f} "
          f"(mean-field baseline {best['mean_field_rel_error']:.4f}) -> {best_path}"
          + (f", installed as {summary['installed']}" if cfg.install else ""))
    return summary


@hydra.main(version_base=None, config_path="../conf", config_name="pretrain_encoder")
def main(cfg: DictConfig) -> None:
    run(cfg)


if __name__ == "__main__":
    main()
