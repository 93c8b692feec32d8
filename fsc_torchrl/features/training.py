"""Training an autoencoder on stored fields: normalisation statistics, MSE + Adam, held-out errors.

The loss is the mean squared error of the normalised field over the cells inside the tank. The
reported error is the relative reconstruction error in physical units over a whole split,

    rel = sqrt( sum_i |x_hat_i - x_i|^2 / sum_i |x_i|^2 ),

next to the same error of the mean-field baseline (every frame reconstructed as the training
set's mean field), so "the encoder beats predicting the average flow" is one comparison.

A run given a ``state_path`` writes its whole training state there (weights, Adam, the learning
rate schedule, the batch sampler's generator, the best state so far) every
``checkpoint_every`` steps, atomically; started again with the same path it continues from
there and ends with the weights an uninterrupted run ends with.
"""

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Optional, Union

import torch

from .atomic import atomic_write
from .autoencoder import FieldAutoencoder
from .checkpoint import CheckpointError

SCALE_FLOOR = 1e-6  #: m/s: a channel with no motion at all keeps a usable scale
STAT_CHUNK = 1024  #: frames per chunk when computing statistics and errors (bounds memory)
LR_SCHEDULES = ("cosine", "constant")
STATE_FORMAT = "fsc_torchrl.encoder_train_state"
STATE_VERSION = 1
STATE_KEYS = ("identity", "step", "model", "optimizer", "scheduler", "generator", "torch_rng", "best",
              "best_state", "running", "elapsed")
#: settings a resumed run may change: they do not alter what is computed
RESUMABLE_CHANGES = ("checkpoint_every", "device")


@dataclass
class TrainSettings:
    steps: int = 2000  #: optimizer steps
    batch_size: int = 64
    lr: float = 1e-3  #: Adam learning rate (the reference's 1e-3)
    lr_schedule: str = "cosine"  #: "cosine": anneal to 0 over ``steps``; "constant"
    eval_every: int = 250  #: steps between validation passes (one more at the end)
    seed: int = 0
    device: str = "cpu"
    checkpoint_every: int = 100  #: steps between writes of the resumable state (with a state_path)

    def __post_init__(self):
        for name in ("steps", "batch_size", "eval_every", "checkpoint_every"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if not self.lr > 0:
            raise ValueError(f"lr must be positive, got {self.lr!r}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"unknown lr_schedule {self.lr_schedule!r}; valid: {list(LR_SCHEDULES)}")

    def to_dict(self) -> dict:
        return asdict(self)


def _chunks(frames: torch.Tensor, device):
    for i in range(0, len(frames), STAT_CHUNK):
        yield frames[i: i + STAT_CHUNK].to(device, torch.float32)


def channel_scale(frames: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Per-channel RMS velocity ``[C]`` (m/s) of ``frames`` ``[N, C, *grid]`` over the cells in ``mask``."""
    if len(frames) == 0:
        raise ValueError("no frames to compute the normalisation from")
    total = torch.zeros(frames.shape[1], dtype=torch.float64)
    for x in _chunks(frames, "cpu"):
        total += (x.double() ** 2 * mask).flatten(2).sum((0, 2))
    count = len(frames) * int(mask.sum())
    return (total / count).sqrt().clamp_min(SCALE_FLOOR).float()


def mean_field(frames: torch.Tensor) -> torch.Tensor:
    """The mean frame ``[C, *grid]`` (m/s)."""
    total = torch.zeros(frames.shape[1:], dtype=torch.float64)
    for x in _chunks(frames, "cpu"):
        total += x.double().sum(0)
    return (total / len(frames)).float()


@torch.no_grad()
def relative_error(reconstruct: Callable[[torch.Tensor], torch.Tensor], frames: torch.Tensor, device="cpu") -> float:
    """``sqrt(sum |reconstruct(x) - x|^2 / sum |x|^2)`` over ``frames`` ``[N, C, *grid]`` (physical units)."""
    err = norm = 0.0
    for x in _chunks(frames, device):
        err += float(((reconstruct(x) - x) ** 2).sum())
        norm += float((x ** 2).sum())
    if norm == 0:
        raise ValueError("relative error of all-zero fields is undefined")
    return math.sqrt(err / norm)


def masked_mse(model: FieldAutoencoder, x: torch.Tensor) -> torch.Tensor:
    """Mean squared error of the normalised reconstruction of ``x`` (m/s) over the cells in the mask."""
    xn = model.normalize(x)
    recon = model.decode_normalized(model.encode_normalized(xn))
    cells = model.mask.sum() * x.shape[0] * x.shape[1]
    return ((recon - xn) ** 2).sum() / cells


def _run_identity(model: FieldAutoencoder, train: torch.Tensor, val: torch.Tensor, settings: TrainSettings) -> dict:
    """What a resumed run must share with the one that wrote the state (as plain JSON)."""
    kept = {k: v for k, v in settings.to_dict().items() if k not in RESUMABLE_CHANGES}
    return json.loads(json.dumps({"settings": kept, "model": model.config.to_dict(),
                                  "train_frames": len(train), "val_frames": len(val)}))


def read_train_state(path: Union[str, Path]) -> dict:
    """The training state written by :func:`train_autoencoder` at ``path`` (its ``step`` and
    ``identity`` tell which run and how far it got)."""
    path = Path(path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises RuntimeError, EOFError, UnpicklingError, ... for bad files
        raise CheckpointError(f"cannot read the encoder training state {path} ({type(e).__name__}: {e}); "
                              f"delete it to train from the start") from e
    if not isinstance(state, dict) or state.get("format") != STATE_FORMAT or state.get("version") != STATE_VERSION:
        found = (state.get("format"), state.get("version")) if isinstance(state, dict) else type(state).__name__
        raise CheckpointError(f"{path} is not an encoder training state of version {STATE_VERSION} "
                              f"(found {found!r}); delete it to train from the start")
    missing = [k for k in STATE_KEYS if k not in state]
    if missing:
        raise CheckpointError(f"the encoder training state {path} lacks {missing}; delete it to train from the start")
    return state


def _flat(identity: dict) -> dict:
    """``{"settings": {"lr": ..}, "train_frames": ..}`` as ``{"settings.lr": .., "train_frames": ..}``."""
    out = {}
    for part, value in identity.items():
        if isinstance(value, dict):
            out.update({f"{part}.{k}": v for k, v in value.items()})
        else:
            out[part] = value
    return out


def _check_same_run(state: dict, identity: dict, path: Path) -> None:
    saved, now = _flat(state["identity"]), _flat(identity)
    differ = sorted(k for k in saved.keys() | now.keys() if saved.get(k) != now.get(k))
    if differ:
        changes = "; ".join(f"{k}: saved {saved.get(k)!r}, now {now.get(k)!r}" for k in differ)
        raise ValueError(f"{path} is the state of a run with other settings or data ({changes}); resume with "
                         f"the same ones, or delete it to train from the start")


def train_autoencoder(model: FieldAutoencoder, train: torch.Tensor, val: torch.Tensor, settings: TrainSettings,
                      log: Optional[Callable[[str, float, int], None]] = None,
                      on_best: Optional[Callable[[FieldAutoencoder, dict], None]] = None,
                      progress: bool = False, state_path: Union[str, Path, None] = None) -> dict:
    """Train ``model`` (its mask and scale already set) on ``train`` frames; validate on ``val``.

    ``train``/``val``: ``[N, C, *grid]`` (m/s, any float dtype; batches are moved to the device).
    ``log(name, value, step)`` receives ``train/mse``, ``val/mse``, ``val/rel_error`` and the
    baseline; ``on_best(model, metrics)`` is called whenever the validation error improves (e.g. to
    save a checkpoint). ``state_path``: where the resumable training state goes every
    ``settings.checkpoint_every`` steps and at the end; if a state is there, the run continues
    from it (same settings and data sizes, else ``ValueError``). The model ends in its best
    state, in eval mode. Returns the best validation metrics (with the baseline's error).
    """
    if len(train) == 0 or len(val) == 0:
        raise ValueError(f"need training and validation frames, got {len(train)} and {len(val)}")
    device = torch.device(settings.device)
    model.to(device)
    log = log or (lambda name, value, step: None)
    torch.manual_seed(settings.seed)
    gen = torch.Generator().manual_seed(settings.seed)
    opt = torch.optim.Adam(model.parameters(), lr=settings.lr)
    sched = (torch.optim.lr_scheduler.CosineAnnealingLR(opt, settings.steps) if settings.lr_schedule == "cosine"
             else None)
    mean = mean_field(train).to(device)
    baseline = relative_error(lambda x: (mean * model.mask).expand_as(x), val, device)
    log("val/mean_field_rel_error", baseline, 0)
    best, best_state = {"val_rel_error": math.inf}, None
    running, done, elapsed = [], 0, 0.0
    identity = _run_identity(model, train, val, settings)
    state_path = Path(state_path) if state_path is not None else None
    if state_path is not None and state_path.exists():
        state = read_train_state(state_path)
        _check_same_run(state, identity, state_path)
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        if sched is not None:
            sched.load_state_dict(state["scheduler"])
        gen.set_state(state["generator"])
        torch.set_rng_state(state["torch_rng"])
        best, best_state, running = state["best"], state["best_state"], state["running"]
        done, elapsed = state["step"], state["elapsed"]
        if progress:
            print(f"resumed from {state_path} at step {done} of {settings.steps}", flush=True)

    def write_state(step: int) -> None:
        state = {"format": STATE_FORMAT, "version": STATE_VERSION, "identity": identity, "step": step,
                 "model": model.state_dict(), "optimizer": opt.state_dict(),
                 "scheduler": sched.state_dict() if sched is not None else None,
                 "generator": gen.get_state(), "torch_rng": torch.get_rng_state(),
                 "best": best, "best_state": best_state, "running": running,
                 "elapsed": elapsed + time.perf_counter() - t0}
        atomic_write(state_path, lambda f: torch.save(state, f))

    t0 = time.perf_counter()
    for step in range(done + 1, settings.steps + 1):
        model.train()
        idx = torch.randint(len(train), (settings.batch_size,), generator=gen)
        loss = masked_mse(model, train[idx].to(device, torch.float32))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if sched is not None:
            sched.step()
        running.append(loss.item())
        if step % settings.eval_every == 0 or step == settings.steps:
            model.eval()
            with torch.no_grad():
                val_mse = sum(float(masked_mse(model, x)) * len(x) for x in _chunks(val, device)) / len(val)
            rel = relative_error(model, val, device)
            metrics = {"step": step, "train_mse": sum(running) / len(running), "val_mse": val_mse,
                       "val_rel_error": rel, "mean_field_rel_error": baseline,
                       "train_seconds": round(elapsed + time.perf_counter() - t0, 1)}
            running = []
            for k in ("train_mse", "val_mse", "val_rel_error"):
                log(k.replace("_", "/", 1), metrics[k], step)
            if progress:
                print(f"step {step}: train mse {metrics['train_mse']:.4f}, val mse {val_mse:.4f}, "
                      f"val rel error {rel:.4f} (mean field {baseline:.4f})", flush=True)
            if rel < best["val_rel_error"]:
                best = metrics
                best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
                if on_best is not None:
                    on_best(model, metrics)
        if state_path is not None and (step % settings.checkpoint_every == 0 or step == settings.steps):
            write_state(step)
    model.load_state_dict(best_state)  # leave the model as its best validation state
    model.eval()
    return best
