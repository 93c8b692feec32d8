"""Training an autoencoder on stored fields: normalisation statistics, MSE + Adam, held-out errors.

The loss is the mean squared error of the normalised field over the cells inside the tank. The
reported error is the relative reconstruction error in physical units over a whole split,

    rel = sqrt( sum_i |x_hat_i - x_i|^2 / sum_i |x_i|^2 ),

next to the same error of the mean-field baseline (every frame reconstructed as the training
set's mean field), so "the encoder beats predicting the average flow" is one comparison.
"""

import math
import time
from dataclasses import asdict, dataclass
from typing import Callable, Optional

import torch

from .autoencoder import FieldAutoencoder

SCALE_FLOOR = 1e-6  #: m/s: a channel with no motion at all keeps a usable scale
STAT_CHUNK = 1024  #: frames per chunk when computing statistics and errors (bounds memory)
LR_SCHEDULES = ("cosine", "constant")


@dataclass
class TrainSettings:
    steps: int = 2000  #: optimizer steps
    batch_size: int = 64
    lr: float = 1e-3  #: Adam learning rate (the reference's 1e-3)
    lr_schedule: str = "cosine"  #: "cosine": anneal to 0 over ``steps``; "constant"
    eval_every: int = 250  #: steps between validation passes (one more at the end)
    seed: int = 0
    device: str = "cpu"

    def __post_init__(self):
        for name in ("steps", "batch_size", "eval_every"):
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


def train_autoencoder(model: FieldAutoencoder, train: torch.Tensor, val: torch.Tensor, settings: TrainSettings,
                      log: Optional[Callable[[str, float, int], None]] = None,
                      on_best: Optional[Callable[[FieldAutoencoder, dict], None]] = None,
                      progress: bool = False) -> dict:
    """Train ``model`` (its mask and scale already set) on ``train`` frames; validate on ``val``.

    ``train``/``val``: ``[N, C, *grid]`` (m/s, any float dtype; batches are moved to the device).
    ``log(name, value, step)`` receives ``train/mse``, ``val/mse``, ``val/rel_error`` and the
    baseline; ``on_best(model, metrics)`` is called whenever the validation error improves (e.g. to
    save a checkpoint). The model ends in its best state, in eval mode. Returns the best
    validation metrics (with the baseline's error).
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
    best = {"val_rel_error": math.inf}
    running, t0 = [], time.perf_counter()
    for step in range(1, settings.steps + 1):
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
                       "train_seconds": round(time.perf_counter() - t0, 1)}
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
    model.load_state_dict(best_state)  # leave the model as its best validation state
    model.eval()
    return best
