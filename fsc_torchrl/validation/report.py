"""The registry of validation cases and their reports: JSON, text summary and plot.

A case is one module that registers a :class:`Case` (its runner, its summary lines and its
plot); :func:`summary_lines` and :func:`plot_case` look it up by name and add what every case
shares (the checks, the wall clock, the figure's layout and file).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Dict

import numpy as np

from .measure import FLUID

JSON_DIGITS = 7  #: significant digits of floats in the JSON output (float32 simulation data)


@dataclass(frozen=True)
class Case:
    """One validation case."""

    name: str
    run: Callable[..., dict]  #: keyword parameters (``conf/case/<name>.yaml``) -> result dict
    summary_lines: Callable[[dict], list]  #: the case's own summary lines of a result
    plot: Callable[[dict], object]  #: a new matplotlib figure of a result (or of its JSON)


CASES: Dict[str, Case] = {}


def register(case: Case) -> Case:
    """Add ``case`` to :data:`CASES` (once per name)."""
    if case.name in CASES:
        raise ValueError(f"validation case {case.name!r} is registered twice")
    CASES[case.name] = case
    return case


def get_case(name: str) -> Case:
    """The registered case called ``name``."""
    if name not in CASES:
        raise ValueError(f"unknown validation case {name!r}; valid: {sorted(CASES)}")
    return CASES[name]


def to_json(result):
    """A copy of ``result`` without private (``"_"``) keys, NumPy types turned into Python ones,
    floats rounded to :data:`JSON_DIGITS` significant digits and non-finite ones as None."""
    if isinstance(result, dict):
        return {str(k): to_json(v) for k, v in result.items() if not str(k).startswith("_")}
    if isinstance(result, (list, tuple)):
        return [to_json(v) for v in result]
    if isinstance(result, np.ndarray):
        return to_json(result.tolist())
    if isinstance(result, (np.bool_,)):
        return bool(result)
    if isinstance(result, np.integer):
        return int(result)
    if isinstance(result, (float, np.floating)):
        x = float(result)
        return float(f"{x:.{JSON_DIGITS}g}") if math.isfinite(x) else None
    return result


def summary_lines(name: str, result: dict) -> list:
    """Short human-readable summary of a result of case ``name``: its measured numbers, then one
    line per check and the wall clock."""
    lines = list(get_case(name).summary_lines(result))
    for key, c in result.get("checks", {}).items():
        v = c["value"]
        vs = f"{v:.4g}" if isinstance(v, float) else str(v)
        lines.append(f"  [{'PASS' if c['passed'] else 'FAIL'}] {key}: {vs} (limit {c['limit']}) - {c['description']}")
    if "wall_clock_s" in result:
        lines.append(f"  wall clock {result['wall_clock_s']:.1f} s")
    return lines


def plot_case(name: str, result: dict, path) -> None:
    """Write the PNG plot of a result of case ``name`` (works on a result dict or its JSON)."""
    case = get_case(name)
    import matplotlib

    matplotlib.use("Agg")  # files only, no display
    import matplotlib.pyplot as plt

    fig = case.plot(result)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def scatter_snapshot(ax, snap: dict, domain, title: str) -> None:
    """Fluid (blue) and solid (red) particles of a snapshot, in the tank's interior ``domain``
    (``{"lo", "hi"}``, or None)."""
    x, mat = snap["x"], snap["mat"]
    fl = mat == FLUID
    ax.scatter(x[fl, 0], x[fl, 1], s=0.3, c="#3c78d7", linewidths=0, rasterized=True)
    ax.scatter(x[~fl, 0], x[~fl, 1], s=0.3, c="#cd3232", linewidths=0, rasterized=True)
    if domain is not None:
        lo, hi = domain["lo"], domain["hi"]
        ax.set_xlim(lo[0], hi[0]); ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal"); ax.set_title(title, fontsize=8); ax.tick_params(labelsize=6)
