"""Learning curves from runs' CSV logs: one run's curve, and mean ± std over seeds per method."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, Mapping, Optional, Sequence

import numpy as np

from .loggers import read_scalar

EVAL_RETURN = "eval/return"
TRAIN_RETURN = "train/episode_return"
CURVE_POINTS = 100  #: frames grid of a mean ± std curve
FIGSIZE = (6.0, 4.0)
DPI = 120


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # files only, no display
    import matplotlib.pyplot as plt

    return plt


BASELINE_STYLES = {"random": "0.35", "heuristic": "C2"}  #: line colours of the baselines


def draw_baselines(ax, baselines: Optional[Mapping[str, dict]]) -> None:
    """Horizontal lines (mean ± standard error bands) of the untrained baselines
    (:func:`~fsc_torchrl.training.baselines.load_baselines`)."""
    for name, entry in (baselines or {}).items():
        color = BASELINE_STYLES.get(name, "C7")
        mean, se = float(entry["mean"]), float(entry.get("se", 0.0))
        ax.axhline(mean, color=color, ls="--", lw=1, label=f"{name} actions ({entry['episodes']} episodes)"
                   if name == "random" else f"{name} ({entry['episodes']} episodes)")
        if se > 0:
            ax.axhspan(mean - se, mean + se, color=color, alpha=0.12, lw=0)


def plot_learning_curve(run_dir, out_path, title: str = "", baselines: Optional[Mapping[str, dict]] = None) -> Path:
    """Training episode returns and deterministic evaluation returns of one run vs frames, with
    the untrained ``baselines`` (``{"random": {mean, se, episodes}, ...}``) as horizontal lines."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=FIGSIZE)
    draw_baselines(ax, baselines)
    steps, values = read_scalar(run_dir, TRAIN_RETURN)
    if len(steps):
        ax.plot(steps, values, color="0.6", lw=1, label="training episodes")
    steps, values = read_scalar(run_dir, EVAL_RETURN)
    if len(steps):
        _, std = read_scalar(run_dir, EVAL_RETURN + "_std")
        ax.plot(steps, values, "o-", color="C0", label="evaluation (deterministic)")
        if len(std) == len(values):
            ax.fill_between(steps, values - std, values + std, color="C0", alpha=0.2)
    ax.set_xlabel("env frames")
    ax.set_ylabel("episode return")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    out_path = Path(out_path)
    fig.savefig(out_path, dpi=DPI)
    plt.close(fig)
    return out_path


def mean_curve(run_dirs: Sequence, name: str = EVAL_RETURN, points: int = CURVE_POINTS):
    """``(frames, mean, std, n)`` of scalar ``name`` over runs, linearly interpolated onto a
    common frame grid up to the shortest run's last logged frame."""
    curves = [read_scalar(d, name) for d in run_dirs]
    curves = [(s, v) for s, v in curves if len(s)]
    if not curves:
        return np.zeros(0), np.zeros(0), np.zeros(0), 0
    start = max(s[0] for s, _ in curves)
    end = min(s[-1] for s, _ in curves)
    grid = np.linspace(start, end, points) if end > start else np.array([end], dtype=float)
    stacked = np.stack([np.interp(grid, s, v) for s, v in curves])
    return grid, stacked.mean(0), stacked.std(0), len(curves)


def plot_convergence(groups: Dict[str, Sequence], out_path, name: str = EVAL_RETURN, title: str = "",
                     baselines: Optional[Mapping[str, dict]] = None, note: str = "") -> Path:
    """One line per method (``label -> run dirs``, e.g. the seeds of a method), mean ± std, and
    the untrained ``baselines`` as horizontal lines; ``note`` (what is averaged, over how many
    episodes) is written under the title."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=FIGSIZE)
    draw_baselines(ax, baselines)
    for i, (label, dirs) in enumerate(groups.items()):
        frames, mean, std, n = mean_curve(dirs, name)
        if not n:
            continue
        ax.plot(frames, mean, color=f"C{i}", label=f"{label} (n={n} seed{'s' if n > 1 else ''})")
        ax.fill_between(frames, mean - std, mean + std, color=f"C{i}", alpha=0.2)
    ax.set_xlabel("env frames")
    ax.set_ylabel(name)
    ax.set_title(f"{title}\n{note}" if note else title, fontsize=9 if note else None)
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=DPI)
    plt.close(fig)
    return out_path


def plot_music_notes(script, hits: Sequence[tuple], control_dt: float, out_path, steps: int, key_names: Sequence[str],
                     title: str = "") -> Path:
    """A piano roll of one music episode: the script's notes (open circles, one colour per ball)
    and the hits (``(step, ball, key, played)``: filled green where the note was played, red x for
    a wrong or mistimed hit), time in s across, keys up."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 3.2), dpi=DPI)
    for j in range(script.n_balls):
        shown = script.times[j] <= steps
        ax.scatter(script.times[j][shown] * control_dt, script.keys[j][shown] + 0.12 * j, s=90, facecolors="none",
                   edgecolors=f"C{j}", label=f"ball {j}: script")
    for played, style in ((True, dict(marker="o", color="C2", s=30)), (False, dict(marker="x", color="C3", s=40))):
        pts = [(t * control_dt, key + 0.12 * j) for t, j, key, ok in hits if ok == played]
        if pts:
            ax.scatter(*zip(*pts), label="played" if played else "wrong / mistimed hit", **style)
    ax.set_yticks(range(len(key_names)), key_names)
    ax.set_xlim(0, steps * control_dt)
    ax.set_ylim(-0.6, len(key_names) - 0.4)
    ax.set_xlabel("time (s)")
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path)
    plt.close(fig)
    return out_path
