"""The paper's result columns (Tables 1 and 2) from evaluation episodes, as Markdown and JSON.

Each column maps to what the envs measure (the last step's ``metrics/<name>`` of an episode):

=====================  =============================================================
task                   columns (metric)
=====================  =============================================================
scoop_balls            #Balls (balls_in_spoon), Reward (episode return)
scoop_target_balls     Suc. Rate % (success), Reward, #Good (good_in_spoon), #Bad (bad_in_spoon)
squeeze_double_walls   #Balls (balls_in_net), Reward
squeeze_single_wall    #Balls (balls_in_net), Reward
squeeze_target_balls   #Good (good_in_net), #Bad (bad_in_net), G/B, Reward, #Steps (good_in_net reached)
balance_* (5 tasks)    Keep Time (keep_time: steps until a body hit a bound, or the time limit),
                       Height Err. m (height_error), Spout Dist. m (spout_distance), Reward
transport_x, _3d       #Targets (targets_reached), Steps/Target (time_to_reach), Keep Time, Reward
music_single, _double  Precision % (hit_precision), #Notes (notes_played), Timing Err. (timing_error,
                       steps), Keep Time, Reward
=====================  =============================================================

The paper has no tables for transport and music (Figs. 14-16 and figures in the text: music's
success rate 85% and double-ball hit precision 75%, which ``Precision %`` measures).

``G/B`` is the ratio of the mean #good to the mean #bad (``inf`` with no bad ball).
``#Steps`` is the control step at which the episode's goal was reached: the first step at which
``good_in_net`` had its final value (the last good ball in; the episode's length where none got
in). The paper reports 215-257 of 300 steps, so its column cannot be the episode length, which
is always the 300-step time limit. Other envs' tables show ``Length``, the mean episode length.
Every column gets mean ± std over the episodes (G/B: the ratio only).
"""

from __future__ import annotations

import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .evaluation import EvalResult

RETURN, LENGTH, RATIO, REACHED = "__return__", "__length__", "__ratio__", "__reached__"
PERCENT = 100.0

#: env name -> [(column, source)]; a source is a metric name, RETURN, LENGTH, (RATIO, num, den),
#: (REACHED, metric) or (metric, factor)
PAPER_COLUMNS: Dict[str, List[Tuple[str, object]]] = {
    "scoop_balls": [("#Balls", "balls_in_spoon"), ("Reward", RETURN)],
    "scoop_target_balls": [("Suc. Rate %", ("success", PERCENT)), ("Reward", RETURN), ("#Good", "good_in_spoon"),
                           ("#Bad", "bad_in_spoon")],
    "squeeze_double_walls": [("#Balls", "balls_in_net"), ("Reward", RETURN)],
    "squeeze_single_wall": [("#Balls", "balls_in_net"), ("Reward", RETURN)],
    "squeeze_target_balls": [("#Good", "good_in_net"), ("#Bad", "bad_in_net"), ("G/B", (RATIO, "good_in_net", "bad_in_net")),
                             ("Reward", RETURN), ("#Steps", (REACHED, "good_in_net"))],
}
PAPER_COLUMNS.update({  # Table 3's keep times, and the balance metrics of each episode (means over its steps)
    name: [("Keep Time", "keep_time"), ("Height Err. m", "height_error"), ("Spout Dist. m", "spout_distance"),
           ("Reward", RETURN)]
    for name in ("balance_ball", "balance_double_ball", "balance_cube", "balance_cross", "balance_octahedron")})
PAPER_COLUMNS.update({
    name: [("#Targets", "targets_reached"), ("Steps/Target", "time_to_reach"), ("Keep Time", "keep_time"),
           ("Reward", RETURN)] for name in ("transport_x", "transport_3d")})
PAPER_COLUMNS.update({
    name: [("Precision %", ("hit_precision", PERCENT)), ("#Notes", "notes_played"), ("Timing Err.", "timing_error"),
           ("Keep Time", "keep_time"), ("Reward", RETURN)] for name in ("music_single", "music_double")})
DEFAULT_COLUMNS = [("Reward", RETURN), ("Length", LENGTH)]


def columns_for(env_name: str) -> List[Tuple[str, object]]:
    return PAPER_COLUMNS.get(env_name, DEFAULT_COLUMNS)


def _stat(values: np.ndarray) -> Dict[str, float]:
    values = np.asarray(values, dtype=np.float64)
    return {"mean": float(values.mean()), "std": float(values.std())}


def paper_metrics(env_name: str, result: EvalResult) -> Dict[str, Dict[str, Optional[float]]]:
    """Column -> ``{"mean", "std"}`` for the task's paper columns."""
    out: Dict[str, Dict[str, Optional[float]]] = {}
    for column, source in columns_for(env_name):
        if source == RETURN:
            out[column] = _stat(result.returns)
        elif source == LENGTH:
            out[column] = _stat(result.lengths)
        elif isinstance(source, tuple) and source[0] == REACHED:
            out[column] = _stat(result.reach_steps[source[1]])
        elif isinstance(source, tuple) and source[0] == RATIO:
            good, bad = result.metrics[source[1]].mean(), result.metrics[source[2]].mean()
            out[column] = {"mean": float(good / bad) if bad > 0 else math.inf, "std": None}
        elif isinstance(source, tuple):
            out[column] = _stat(result.metrics[source[0]] * source[1])
        else:
            if source not in result.metrics:
                raise KeyError(f"env {env_name!r} reports no metric {source!r}; has {sorted(result.metrics)}")
            out[column] = _stat(result.metrics[source])
    return out


def format_cell(stat: Dict[str, Optional[float]], digits: int = 2) -> str:
    mean, std = stat["mean"], stat.get("std")
    if mean is None:
        return "–"
    if math.isinf(mean):
        return "inf"
    return f"{mean:.{digits}f}" if std is None else f"{mean:.{digits}f} ± {std:.{digits}f}"


def markdown_table(rows: Sequence[Tuple[str, Dict[str, Dict[str, Optional[float]]]]], first_column: str = "Method") -> str:
    """A Markdown table: one row per ``(label, column -> stat)``; columns in first-seen order."""
    columns: List[str] = []
    for _, stats in rows:
        columns += [c for c in stats if c not in columns]
    lines = ["| " + " | ".join([first_column, *columns]) + " |", "|" + "---|" * (len(columns) + 1)]
    for label, stats in rows:
        cells = [format_cell(stats[c]) if c in stats else "–" for c in columns]
        lines.append("| " + " | ".join([label, *cells]) + " |")
    return "\n".join(lines) + "\n"


def pooled(stats: Sequence[Tuple[Optional[float], Optional[float], int]]) -> Dict[str, Optional[float]]:
    """Mean and std over every episode of several evaluations given as ``(mean, std, episodes)``
    each: the law of total variance, exact. Entries without a mean or std are skipped."""
    stats = [(m, s, n) for m, s, n in stats if m is not None and s is not None and n]
    if not stats:
        return {"mean": None, "std": None}
    total = sum(n for _, _, n in stats)
    mean = sum(m * n for m, _, n in stats) / total
    var = sum(n * (s * s + (m - mean) ** 2) for m, s, n in stats) / total
    return {"mean": float(mean), "std": float(math.sqrt(var))}


def jsonable(value):
    """``value`` with non-finite floats as strings (``"inf"``, ``"nan"``): strict JSON."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
