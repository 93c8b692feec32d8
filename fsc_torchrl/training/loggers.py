"""Run logging through TorchRL's loggers (``torchrl.record.loggers``).

Every run writes CSV scalars (``CSVLogger``: ``<run_dir>/logs/scalars/<name>.csv``, one
``step,value`` line per call, appended across resumes; a resume first drops the lines past its
checkpoint, logged by a session killed before its next checkpoint) because the learning-curve
plot and ``recipes/report.py`` read them; ``logger=wandb`` (offline unless configured) or
``logger=tensorboard`` log the same scalars there too. Steps are env frames.

With a dashboard backend and ``logger.media: true`` the end of a run also goes there as media
(:meth:`RunLogger.log_media`): the learning curve as an image, the final evaluation as a table
and a rollout of the final policy as a video (wandb: ``wandb.Image`` / ``wandb.Table`` /
``wandb.Video``; TensorBoard: the image and the table as text, no video: its ``add_video`` needs
moviepy). An offline wandb run keeps them under ``<run_dir>/wandb/offline-run-*/files/media``,
and ``wandb sync <run_dir>/wandb/offline-run-*`` uploads them with the scalars and the config.
"""

from __future__ import annotations

import csv
import logging
import os
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from omegaconf import DictConfig, OmegaConf
from torchrl.record.loggers import CSVLogger, Logger

from .config import LOGGER_BACKENDS

log = logging.getLogger(__name__)

CSV_EXP_NAME = "logs"  #: CSVLogger writes <run_dir>/<exp_name>/scalars


def scalars_dir(run_dir) -> Path:
    return Path(run_dir) / CSV_EXP_NAME / "scalars"


def _wandb_logger(logger_cfg: DictConfig, run_dir: Path, exp_name: str) -> Logger:
    from torchrl.record.loggers import WandbLogger

    mode = logger_cfg.get("mode", "offline")
    if mode not in ("offline", "online"):
        raise ValueError(f"unknown logger.mode {mode!r}; valid: ['offline', 'online']")
    extra = {"entity": logger_cfg.entity} if logger_cfg.get("entity") else {}
    return WandbLogger(exp_name, offline=mode == "offline", save_dir=str(run_dir), project=logger_cfg.project,
                       log_env_packages=False, **extra)


def _tensorboard_logger(run_dir: Path, exp_name: str) -> Logger:
    try:
        from torchrl.record.loggers import TensorboardLogger

        return TensorboardLogger(exp_name, log_dir=str(run_dir / "tensorboard"))
    except ImportError as err:
        raise ImportError(f"logger=tensorboard needs the tensorboard package ({err}); install it "
                          f"(pip install tensorboard) or use logger=csv or logger=wandb") from err


class RunLogger:
    """CSV plus the configured backend; ``log(scalars, step)`` writes to all of them."""

    def __init__(self, logger_cfg: DictConfig, run_dir, exp_name: str) -> None:
        backend = logger_cfg.backend
        if backend not in LOGGER_BACKENDS:
            raise ValueError(f"unknown logger {backend!r}; valid: {list(LOGGER_BACKENDS)}")
        self.run_dir = run_dir = Path(run_dir)
        self.loggers: List[Logger] = [CSVLogger(CSV_EXP_NAME, log_dir=str(run_dir))]
        if backend == "wandb":
            self.loggers.append(_wandb_logger(logger_cfg, run_dir, exp_name))
        elif backend == "tensorboard":
            self.loggers.append(_tensorboard_logger(run_dir, exp_name))

    def log(self, scalars: Dict[str, float], step: int) -> None:
        for name, value in scalars.items():
            if value is None or not np.isfinite(value):
                continue
            for logger in self.loggers:
                logger.log_scalar(name, float(value), step=int(step))

    def discard_after(self, step: int) -> int:
        """Drop the CSV lines logged past ``step`` (a resume from a checkpoint at ``step``: what a
        killed session logged after it describes work the resumed run does again). Each file is
        rewritten atomically; returns the number of lines dropped. The dashboards keep theirs
        (wandb and TensorBoard show the later value of a step logged twice)."""
        dropped = 0
        for path in sorted(scalars_dir(self.run_dir).rglob("*.csv")):
            with open(path, newline="") as fh:
                rows = list(csv.reader(fh))
            kept = [row for row in rows if not _logged_after(row, step)]
            if len(kept) == len(rows):
                continue
            dropped += len(rows) - len(kept)
            tmp = path.with_name(path.name + ".tmp")
            with open(tmp, "w", newline="") as fh:
                csv.writer(fh, lineterminator="\n").writerows(kept)  # as CSVLogger writes them
            os.replace(tmp, path)
        return dropped

    @property
    def dashboards(self) -> List[Logger]:
        """The backends beyond the CSV files (wandb, TensorBoard)."""
        return self.loggers[1:]

    @property
    def takes_video(self) -> bool:
        return any(type(logger).__name__ == "WandbLogger" for logger in self.dashboards)

    def log_media(self, step: int, images: Optional[Dict[str, Path]] = None,
                  tables: Optional[Dict[str, Tuple[Sequence[str], Sequence[Sequence]]]] = None,
                  videos: Optional[Dict[str, Path]] = None, fps: int = 25) -> None:
        """Image files, tables (``name -> (columns, rows)``) and video files (GIF) into the
        dashboards; the CSV logger keeps files, not media."""
        images, tables, videos = images or {}, tables or {}, videos or {}
        for logger in self.dashboards:
            if type(logger).__name__ == "WandbLogger":
                import wandb

                media = {name: wandb.Image(str(path)) for name, path in images.items()}
                media.update({name: wandb.Table(columns=list(cols), data=[list(r) for r in rows])
                              for name, (cols, rows) in tables.items()})
                media.update({name: wandb.Video(str(path), fps=fps, format="gif") for name, path in videos.items()})
                if media:
                    logger.experiment.log(media, step=int(step))
            elif type(logger).__name__ == "TensorboardLogger":
                import matplotlib.image as mpimg

                for name, path in images.items():
                    logger.experiment.add_image(name, mpimg.imread(str(path))[..., :3], int(step), dataformats="HWC")
                for name, (cols, rows) in tables.items():
                    lines = ["| " + " | ".join(map(str, cols)) + " |", "|" + "---|" * len(cols)]
                    lines += ["| " + " | ".join(map(str, r)) + " |" for r in rows]
                    logger.experiment.add_text(name, "\n".join(lines), int(step))

    def log_hparams(self, cfg: DictConfig) -> None:
        hparams = OmegaConf.to_container(cfg, resolve=True)
        for logger in self.loggers:
            try:
                logger.log_hparams(hparams)
            except Exception as err:  # a backend refusing nested configs must not stop training
                log.warning("%s could not log the config: %s", type(logger).__name__, err)

    def close(self) -> None:
        for logger in self.loggers[1:]:
            finish = getattr(getattr(logger, "experiment", None), "finish", None)
            if callable(finish):
                finish()


def _logged_after(row: List[str], step: int) -> bool:
    logged = _step_of(row)
    return logged is not None and logged > step


def _step_of(row: List[str]) -> Optional[int]:
    """The step of a ``step,value`` CSV line; None for anything else."""
    if len(row) != 2:
        return None
    try:
        return int(float(row[0]))
    except ValueError:
        return None


def read_scalar(run_dir, name: str) -> Tuple[np.ndarray, np.ndarray]:
    """``(steps, values)`` of scalar ``name`` of a run's CSV log, sorted by step; a step logged
    twice (a resumed run repeating a few frames) keeps its last value. Empty if not logged."""
    path = scalars_dir(run_dir) / f"{name}.csv"
    if not path.is_file():
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    by_step: Dict[int, float] = {}
    with open(path, newline="") as fh:
        for row in csv.reader(fh):
            step = _step_of(row)
            if step is not None:
                try:
                    by_step[step] = float(row[1])
                except ValueError:
                    continue
    steps = np.array(sorted(by_step), dtype=np.int64)
    return steps, np.array([by_step[s] for s in steps])
