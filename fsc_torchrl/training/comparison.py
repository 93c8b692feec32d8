"""Compare training runs (``recipes/report.py``): group runs into methods (runs that differ only
in their seed), plot mean ± std convergence curves per env and tabulate final results.

A run is a ``run_dir`` of ``recipes/train.py``: its ``config.yaml`` names the method, its
``summary.json`` holds the final evaluation, its CSV logs the curve, and an optional
``evaluation/results.json`` (``recipes/evaluate.py checkpoint=<run_dir> out_dir=<run_dir>/evaluation``,
more episodes than training's evaluations; another folder with ``evaluation=<name>``) gives the
pooled column, where the untrained baselines of :mod:`.baselines` (same protocol) appear too, and
how far each method lies above random actions in standard errors of the difference.
"""

from __future__ import annotations

import glob
import json
import logging
import math
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterable, List, Sequence

import numpy as np
from omegaconf import OmegaConf

from .baselines import load_baselines
from .config import CONFIG_FILE, SUMMARY_FILE
from .plots import EVAL_RETURN, plot_convergence
from .tables import columns_for, jsonable, markdown_table, pooled

log = logging.getLogger(__name__)

#: config values that make a method (seed excluded)
DEFAULT_GROUP_BY = ("algo.name", "exploration.kind", "features.kind", "fedg.enabled")
#: a run's evaluation on many episodes (recipes/evaluate.py ... out_dir=<run_dir>/evaluation)
EVALUATION_RESULTS = Path("evaluation") / "results.json"
POOLED = "Return, pooled episodes (mean ± s.e.)"
#: (pooled mean - random actions' mean) / s.e. of that difference (the two samples independent)
ABOVE_RANDOM = "Above random actions (s.e.)"
ALL_EPISODES = "{column}, all episodes (mean ± std)"


@dataclass
class Run:
    path: Path
    env: str
    method: str
    seed: int
    summary: dict
    quality: str | None = None
    evaluation: dict | None = None  #: recipes/evaluate.py's results.json of the run, if any
    eval_episodes: int | None = None  #: episodes of each evaluation during training (a curve's point)


def expand_runs(patterns: Iterable[str]) -> List[Path]:
    """Run dirs from paths and globs (dirs holding a config.yaml), in order, without repeats."""
    found: "OrderedDict[Path, None]" = OrderedDict()
    for pattern in patterns:
        matches = sorted(glob.glob(str(pattern))) or [str(pattern)]
        for match in matches:
            path = Path(match)
            if (path / CONFIG_FILE).is_file():
                found[path] = None
            else:
                log.warning("skipping %s: not a train run directory (no %s)", path, CONFIG_FILE)
    return list(found)


def _method_label(values: dict, varying: Sequence[str]) -> str:
    """The algo name, plus the other grouping values that differ between the runs."""
    parts = [str(values.get("algo.name", "run"))]
    for key in varying:
        if key == "algo.name":
            continue
        if key == "fedg.enabled":
            parts.append("fedg" if values[key] else "no fedg")
        else:
            parts.append(f"{key.split('.')[0]}={values[key]}")
    return " ".join(parts)


def load_runs(run_dirs: Sequence[Path], group_by: Sequence[str] = DEFAULT_GROUP_BY,
              evaluation: str = EVALUATION_RESULTS.parent.name) -> List[Run]:
    """The runs in ``run_dirs``; each one's ``<run_dir>/<evaluation>/results.json``, where it
    exists, gives the report's pooled column."""
    if not evaluation or Path(evaluation).name != evaluation:
        raise ValueError(f"evaluation must name a folder inside each run directory, got {evaluation!r}")
    loaded = []
    for path in run_dirs:
        cfg = OmegaConf.load(path / CONFIG_FILE)
        summary_file = path / SUMMARY_FILE
        summary = json.loads(summary_file.read_text()) if summary_file.is_file() else {}
        if not summary:
            log.warning("%s has no %s yet (running or stopped early): only its curve is used", path, SUMMARY_FILE)
        values = {key: OmegaConf.select(cfg, key) for key in group_by}
        loaded.append((path, cfg, values, summary))
    varying = [k for k in group_by if len({str(v[k]) for _, _, v, _ in loaded}) > 1]
    runs = []
    for path, cfg, values, summary in loaded:
        results = path / evaluation / EVALUATION_RESULTS.name
        runs.append(Run(path, cfg.env_name, _method_label(values, varying), int(cfg.seed), summary,
                        quality=OmegaConf.select(cfg, "env.quality"),
                        eval_episodes=OmegaConf.select(cfg, "eval.episodes"),
                        evaluation=json.loads(results.read_text()) if results.is_file() else None))
    return runs


def _pooled(returns: List[float]) -> dict:
    """Mean ± standard error of episode returns pooled over seeds."""
    values = np.asarray(returns, dtype=float)
    return {"mean": float(values.mean()), "std": float(values.std() / np.sqrt(len(values))), "episodes": len(values)}


def _over_seeds(values: List[float]) -> dict:
    values = [v for v in values if v is not None and np.isfinite(v)]
    if not values:
        return {"mean": None, "std": None}
    return {"mean": float(np.mean(values)), "std": float(np.std(values))}


def above_random(method: dict, random_actions: dict) -> dict:
    """How many standard errors of the difference ``method`` (a pooled mean ± s.e.) lies above
    random actions (a baseline entry: mean, se): (m - r) / sqrt(se_m² + se_r²)."""
    se = math.hypot(method["std"], random_actions["se"])
    if not se > 0:
        raise ValueError(f"the difference to random actions has no spread (s.e. {method['std']} and "
                         f"{random_actions['se']}): more than one episode each is needed")
    return {"mean": (method["mean"] - random_actions["mean"]) / se, "std": None}


def comparison(runs: Sequence[Run]) -> Dict[str, Dict[str, dict]]:
    """env -> method -> {"seeds", "frames", "columns": column -> mean ± std over seeds}."""
    table: Dict[str, Dict[str, dict]] = OrderedDict()
    for run in runs:
        table.setdefault(run.env, OrderedDict()).setdefault(run.method, {"runs": []})["runs"].append(run)
    out: Dict[str, Dict[str, dict]] = OrderedDict()
    for env, methods in table.items():
        out[env] = OrderedDict()
        for method, entry in methods.items():
            done = [r for r in entry["runs"] if r.summary]
            columns = {"Final eval return": _over_seeds([r.summary.get("final_eval_return") for r in done])}
            for column, _ in columns_for(env):
                columns[column] = _over_seeds([r.summary.get("paper_metrics", {}).get(column, {}).get("mean") for r in done])
            columns["Q bias"] = _over_seeds([r.summary.get("q_bias") for r in done])
            evaluated = [r for r in entry["runs"] if r.evaluation]
            if evaluated:
                columns[POOLED] = _pooled([x for r in evaluated for x in r.evaluation["per_episode"]["return"]])
                for column, _ in columns_for(env):  # the paper's protocol: every episode of every seed
                    stats = [r.evaluation.get("paper_metrics", {}).get(column, {}) for r in evaluated]
                    columns[ALL_EPISODES.format(column=column)] = pooled(
                        [(st.get("mean"), st.get("std"), len(r.evaluation["per_episode"]["return"]))
                         for st, r in zip(stats, evaluated)])
            out[env][method] = {
                "seeds": sorted(r.seed for r in entry["runs"]),
                "frames": sorted({r.summary.get("frames") for r in done}),
                "run_dirs": [str(r.path) for r in entry["runs"]],
                "columns": columns,
            }
    return out


def write_report(runs: Sequence[Run], out_dir, metric: str = EVAL_RETURN) -> dict:
    """convergence_<env>.png per env, comparison.md and comparison.json in ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    table = comparison(runs)
    lines = ["# Comparison of training runs", "",
             "Mean ± std over seeds of each method's final deterministic evaluation "
             "(paper columns: the mean over evaluation episodes of each seed); the 'all episodes' columns "
             "pool every episode of every seed's evaluation (mean ± std over seeds and episodes, the paper's "
             "protocol). Each row names its seeds; the note under each table the episodes per seed.", ""]
    plots, baselines = {}, {}
    for env, methods in table.items():
        quality = next((r.quality for r in runs if r.env == env), None)
        baselines[env] = load_baselines(env, quality)
        groups = {method: entry["run_dirs"] for method, entry in methods.items()}
        points = sorted({r.eval_episodes for r in runs if r.env == env and r.eval_episodes})
        png = plot_convergence(groups, out_dir / f"convergence_{env}.png", name=metric, title=env,
                               baselines=baselines[env] if metric == EVAL_RETURN else None,
                               note=f"mean ± std over seeds; a point: {'/'.join(map(str, points)) or '?'} "
                                    f"evaluation episodes per seed")
        plots[env] = str(png)
        random_actions = baselines[env].get("random")
        for entry in methods.values():
            if random_actions and POOLED in entry["columns"]:
                entry["columns"][ABOVE_RANDOM] = above_random(entry["columns"][POOLED], random_actions)
        rows = [(f"{method} (seeds {','.join(map(str, entry['seeds']))})", entry["columns"]) for method, entry in methods.items()]
        for name, entry in baselines[env].items():
            rows.append((f"{name} ({entry['episodes']} episodes)",
                         {POOLED: {"mean": entry["mean"], "std": entry["se"]}}))
        episodes = sorted({len(r.evaluation["per_episode"]["return"]) for r in runs if r.env == env and r.evaluation})
        note = (f"Pooled column: every episode of each seed's evaluation ({'/'.join(map(str, episodes))} episodes "
                f"per seed, recipes/evaluate.py) and the baselines' episodes, same protocol (eval seed 12345)."
                if episodes else "")
        if episodes and random_actions:
            note += (f" {ABOVE_RANDOM}: (pooled mean − random actions' mean) / √(s.e.² + s.e.²), the two "
                     f"standard errors of the pooled column.")
        lines += [f"## {env}", "", f"![convergence]({png.name})", "", markdown_table(rows), "", note, ""]
    (out_dir / "comparison.md").write_text("\n".join(lines))
    result = {"metric": metric, "plots": plots, "table": table, "baselines": baselines}
    with open(out_dir / "comparison.json", "w") as fh:
        json.dump(jsonable(result), fh, indent=2)
    return result
