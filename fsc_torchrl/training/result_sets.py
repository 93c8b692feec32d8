"""Result sets: the runs behind a table or figure, trained, evaluated, kept and reported by one
command (``recipes/reproduce.py results=<set> budget=<cpu|paper>``).

A set (``conf/results/<name>.yaml``) is a list of ``groups`` (tasks x methods x seeds; a method
is a label and the training overrides that make it), the logged ``metrics`` to plot, the
``evaluations`` each finished run gets (a directory under the run and the options of
``recipes/evaluate.py``: more episodes, another body, other resolutions), the evaluation whose
episodes the comparison pools (``compare_on``, default the main ``evaluation``) and one entry per
``budget``: the experiment preset family (``experiment=<family>/<task>``), the seeds, the
evaluation episodes and where runs train, are kept and reported.

A planned run is identified by ``<task>/<label>/seed<k>`` inside its budget's store, so two
sets that share a store (e.g. Table 1 and the issue-12 matrix at ``budget=cpu``) share their
runs: a run kept by one is not trained again by the other.

Each run goes through these states (:func:`run_state`):

``kept``      its small files are in the checkout (``<kept>/``) with every evaluation of the set;
``evaluate``  trained (a finished ``summary.json``), evaluations missing;
``blocked``   kept, evaluations missing, and neither its checkpoints nor a kept controller to run
              them on (kept before controllers were); skipped, and the set run fails at the end
              naming it;
``resume``    interrupted: continued with ``resume=``;
``train``     not started.

What is kept of a run (config, CSV logs, summary, curve, evaluations and ``controller.pt``, the
acting networks: :func:`~fsc_torchrl.training.controllers.export_controller`) is small; its
checkpoints and replay stay in ``<root>/`` and do not outlive a machine that keeps only the
checkout. Because the controller is kept, an evaluation added to a set later runs on a kept
run as well (``recipes/evaluate.py checkpoint=<kept dir>`` loads it).
"""

from __future__ import annotations

import json
import logging
import math
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

from omegaconf import DictConfig, ListConfig, OmegaConf

from .checkpoint import CHECKPOINTS_DIR, list_checkpoints
from .comparison import EVALUATION_RESULTS
from .config import SUMMARY_FILE, conf_dir
from .controllers import CONTROLLER_FILE, export_controller
from .policy_eval import RESULTS_JSON, TRANSFER_JSON
from .tables import format_cell, jsonable, pooled

log = logging.getLogger(__name__)

MAIN_EVALUATION = EVALUATION_RESULTS.parent.name  #: the run's evaluation directory, read by recipes/report.py
STATES = ("kept", "evaluate", "blocked", "resume", "train")
#: what the kept copy of a run leaves out (big, or only useful on the machine that trained it)
NOT_KEPT = (CHECKPOINTS_DIR, "replay", "videos", ".lock")
RESULT_FILES = (RESULTS_JSON, TRANSFER_JSON)  #: an evaluation directory is done when it holds one


@dataclass(frozen=True)
class Evaluation:
    """One evaluation of every finished run: ``recipes/evaluate.py checkpoint=<run>
    out_dir=<run>/<name> episodes=<episodes or the budget's> <overrides>``; ``column`` is the paper column the
    set's evaluation table shows (``transfer.json`` evaluations: one cell per resolution)."""

    name: str
    overrides: Tuple[str, ...] = ()
    column: str = "Reward"
    title: str = ""
    episodes: Optional[int] = None  #: None: the budget's


@dataclass(frozen=True)
class Budget:
    name: str
    experiment: str  #: preset family: a run of task t trains experiment=<experiment>/<t>
    seeds: Tuple[int, ...]
    episodes: int  #: evaluation episodes of each finished run
    root: Path  #: where runs train (checkpoints, replay)
    kept: Path  #: where finished runs' small files go
    reports: Path  #: the set's report
    overrides: Tuple[str, ...] = ()  #: added to every training command of this budget
    hours: Optional[float] = None  #: the budget's estimated wall time on the machine it is meant for


@dataclass(frozen=True)
class PlannedRun:
    task: str
    label: str
    seed: int
    overrides: Tuple[str, ...]  #: the method's training overrides, then the budget's
    run_dir: Path
    kept_dir: Path

    @property
    def key(self) -> str:
        return f"{self.task}:{self.label}:{self.seed}"


@dataclass
class ResultSet:
    name: str
    describes: str
    groups: List[dict]
    metrics: Tuple[str, ...]
    evaluations: Tuple[Evaluation, ...]
    budgets: Dict[str, Budget] = field(default_factory=dict)
    compare_on: str = MAIN_EVALUATION  #: the evaluation whose episodes comparison.md pools

    def budget(self, name: str) -> Budget:
        if name not in self.budgets:
            raise ValueError(f"result set {self.name!r} has no budget {name!r}; it has {sorted(self.budgets)}")
        return self.budgets[name]

    def plan(self, budget: str, only: Optional[Sequence[str]] = None) -> List[PlannedRun]:
        """The runs of ``budget``, seed by seed (every task and method of seed 0 first), or the
        ``only`` ones (``task:label:seed``, in the set's order)."""
        b = self.budget(budget)
        seeds = sorted({s for g in self.groups for s in _group_seeds(g, b)})
        runs = []
        for seed in seeds:
            for group in self.groups:
                if seed not in _group_seeds(group, b):
                    continue
                for task in group["tasks"]:
                    for label, overrides in group["methods"].items():
                        rel = Path(task) / label / f"seed{seed}"
                        runs.append(PlannedRun(task, label, seed, tuple(overrides) + b.overrides,
                                               b.root / rel, b.kept / rel))
        if only:
            known = {r.key: r for r in runs}
            unknown = [k for k in only if k not in known]
            if unknown:
                raise ValueError(f"only={list(only)}: {unknown} not in result set {self.name!r} at budget={budget}; "
                                 f"its runs: {list(known)}")
            runs = [r for r in runs if r.key in set(only)]
        return runs


def _group_seeds(group: dict, budget: Budget) -> Tuple[int, ...]:
    seeds = group.get("seeds")
    if isinstance(seeds, Mapping):  # per budget
        seeds = seeds.get(budget.name)
    return tuple(int(s) for s in (budget.seeds if seeds is None else seeds))


def _strings(value, where: str) -> Tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, str) or not isinstance(value, (list, tuple, ListConfig)):
        raise ValueError(f"{where} must be a list of overrides (key=value strings), got {value!r}")
    for item in value:
        if not isinstance(item, str) or "=" not in item:
            raise ValueError(f"{where}: {item!r} is not a key=value override")
    return tuple(str(v) for v in value)


def result_set_from_config(cfg: DictConfig) -> ResultSet:
    """A :class:`ResultSet` from a ``conf/results/<name>.yaml`` node (checked: every task known,
    every method's overrides key=value strings, every budget's fields present)."""
    tasks_known = sorted(p.stem for p in (conf_dir() / "env").glob("*.yaml"))
    data = OmegaConf.to_container(cfg, resolve=True)
    name = data.get("name")
    for key in ("name", "groups", "budgets"):
        if not data.get(key):
            raise ValueError(f"result set {name!r} needs {key!r}")
    groups = []
    for i, group in enumerate(data["groups"]):
        where = f"result set {name!r} group {i}"
        tasks, methods = group.get("tasks"), group.get("methods")
        if not tasks or not methods:
            raise ValueError(f"{where} needs tasks and methods")
        unknown = [t for t in tasks if t not in tasks_known]
        if unknown:
            raise ValueError(f"{where}: unknown task(s) {unknown}; valid (conf/env/): {tasks_known}")
        groups.append({"tasks": list(tasks), "seeds": group.get("seeds"),
                       "methods": {str(label): _strings(o, f"{where} method {label!r}") for label, o in methods.items()}})
    evaluations = []
    for ev_name, ev in (data.get("evaluations") or {MAIN_EVALUATION: {}}).items():
        ev = ev or {}
        episodes = ev.get("episodes")
        evaluations.append(Evaluation(str(ev_name), _strings(ev.get("overrides"), f"evaluation {ev_name!r}"),
                                      str(ev.get("column", "Reward")), str(ev.get("title", "")),
                                      None if episodes is None else int(episodes)))
    if MAIN_EVALUATION not in [e.name for e in evaluations]:
        evaluations.insert(0, Evaluation(MAIN_EVALUATION))
    compare_on = str(data.get("compare_on") or MAIN_EVALUATION)
    on = next((e for e in evaluations if e.name == compare_on), None)
    if on is None or on.overrides:
        raise ValueError(f"result set {name!r}: compare_on={compare_on!r} must name one of its evaluations without "
                         f"overrides (the trained task as it is, beside the baselines); its evaluations: "
                         f"{[e.name for e in evaluations]}")
    budgets = {}
    for b_name, b in data["budgets"].items():
        missing = [k for k in ("experiment", "seeds", "episodes", "root", "kept", "reports") if b.get(k) is None]
        if missing:
            raise ValueError(f"result set {name!r} budget {b_name!r} lacks {missing}")
        budgets[b_name] = Budget(str(b_name), str(b["experiment"]), tuple(int(s) for s in b["seeds"]), int(b["episodes"]),
                                 Path(b["root"]), Path(b["kept"]), Path(b["reports"]),
                                 _strings(b.get("overrides"), f"budget {b_name!r} overrides"), b.get("hours"))
    return ResultSet(str(name), str(data.get("describes", "")), groups, tuple(data.get("metrics") or ["eval/return"]),
                     tuple(evaluations), budgets, compare_on)


def check_presets(result_set: ResultSet, runs: Sequence[PlannedRun], budget: str) -> None:
    """Every run's preset exists and its training config composes and validates (a bad
    combination, e.g. an on-policy method with FEDG, fails here, before hours of training)."""
    from .config import compose_config, validate_config

    b = result_set.budget(budget)
    for run in runs:
        preset = conf_dir() / "experiment" / b.experiment / f"{run.task}.yaml"
        if not preset.is_file():
            raise ValueError(f"result set {result_set.name!r} run {run.key}: no preset experiment={b.experiment}/{run.task} "
                             f"({preset} does not exist)")
        try:
            validate_config(compose_config(train_overrides(run, b)))
        except Exception as err:  # noqa: BLE001 - re-raised with the run named
            raise ValueError(f"result set {result_set.name!r} run {run.key} (budget={budget}): {err}") from err


def train_overrides(run: PlannedRun, budget: Budget) -> List[str]:
    return [f"experiment={budget.experiment}/{run.task}", f"seed={run.seed}", f"run_dir={run.run_dir}",
            "progress_bar=false", *run.overrides]


def _finished(run_dir: Path) -> bool:
    summary = run_dir / SUMMARY_FILE
    if not summary.is_file():
        return False
    s = json.loads(summary.read_text())
    return int(s.get("frames", 0)) >= int(s.get("total_frames", math.inf)) and not s.get("interrupted", True)


def evaluation_done(run_dir: Path, evaluation: Evaluation) -> bool:
    return any((run_dir / evaluation.name / f).is_file() for f in RESULT_FILES)


def run_state(run: PlannedRun, evaluations: Sequence[Evaluation]) -> str:
    """One of :data:`STATES`."""
    if run.kept_dir.is_dir() and all(evaluation_done(run.kept_dir, e) for e in evaluations):
        return "kept"
    if _finished(run.run_dir):
        return "evaluate"
    if (run.kept_dir / SUMMARY_FILE).is_file():
        return "evaluate" if (run.kept_dir / CONTROLLER_FILE).is_file() else "blocked"
    if list_checkpoints(run.run_dir):
        return "resume"
    return "train"


def _recipe(name: str, overrides: Sequence[str]) -> None:
    command = [sys.executable, str(conf_dir().parent / "recipes" / f"{name}.py"), *overrides]
    log.info("running %s", " ".join(command))
    subprocess.run(command, check=True)


def keep(run: PlannedRun) -> None:
    """Copy the run's small files to its kept directory and export its controller there."""
    run.kept_dir.mkdir(parents=True, exist_ok=True)
    for item in run.run_dir.iterdir():
        if item.name in NOT_KEPT:
            continue
        target = run.kept_dir / item.name
        if item.is_dir():
            shutil.copytree(item, target, dirs_exist_ok=True)
        else:
            shutil.copy2(item, target)
    if list_checkpoints(run.run_dir):
        export_controller(run.run_dir, Path(CONTROLLER_FILE).stem, directory=run.kept_dir,
                          info={"run": run.key, "kept_from": str(run.run_dir)})


def execute(result_set: ResultSet, runs: Sequence[PlannedRun], budget: str) -> None:
    """Train (or resume), evaluate and keep every run of ``runs`` in turn."""
    b = result_set.budget(budget)
    blocked = []
    for run in runs:
        state = run_state(run, result_set.evaluations)
        log.info("== %s: %s", run.key, state)
        if state == "kept":
            continue
        if state == "blocked":
            missing = [e.name for e in result_set.evaluations if not evaluation_done(run.kept_dir, e)]
            log.error("%s: evaluations %s are missing, and neither its checkpoints (%s) nor a kept controller (%s) "
                      "exist to run them; skipped (delete %s to train it again)", run.key, missing, run.run_dir,
                      run.kept_dir / CONTROLLER_FILE, run.kept_dir)
            blocked.append(run.key)
            continue
        if state == "train":
            _recipe("train", train_overrides(run, b))
        elif state == "resume":
            _recipe("train", [f"resume={run.run_dir}", "progress_bar=false"])
        trained_here = _finished(run.run_dir)
        source = run.run_dir if trained_here and list_checkpoints(run.run_dir) else run.kept_dir
        for evaluation in result_set.evaluations:
            if evaluation_done(source, evaluation) or evaluation_done(run.kept_dir, evaluation):
                continue
            _recipe("evaluate", [f"checkpoint={source}", f"episodes={evaluation.episodes or b.episodes}", "video=false",
                                 f"out_dir={source / evaluation.name}", *evaluation.overrides])
        if source == run.run_dir:
            keep(run)
    if blocked:
        raise RuntimeError(f"runs {blocked} could not be evaluated (no checkpoints, no kept controller); the other "
                           f"runs are done")


def _evaluation_cells(run_dir: Path, evaluation: Evaluation) -> Dict[str, Tuple[float, float, int]]:
    """Sub-column -> (mean, std, episodes) of ``evaluation.column`` in one run's evaluation: one
    cell, or one per resolution of a transfer evaluation."""
    folder = run_dir / evaluation.name
    if (folder / TRANSFER_JSON).is_file():
        transfer = json.loads((folder / TRANSFER_JSON).read_text())
        out = {}
        for res, entry in transfer["resolutions"].items():
            stat = entry["paper_metrics"].get(evaluation.column) or entry["return"]
            out[f"{evaluation.title or evaluation.name} {res}x ({entry['grid']}²)"] = (
                stat["mean"], stat["std"], int(entry["episodes"]))
        return out
    results = json.loads((folder / RESULTS_JSON).read_text())
    stat = results["paper_metrics"].get(evaluation.column)
    if stat is None:
        raise KeyError(f"{folder}/results.json has no column {evaluation.column!r}; has {list(results['paper_metrics'])}")
    return {evaluation.title or evaluation.name: (stat["mean"], stat["std"], int(results["episodes"]))}


def evaluation_table(result_set: ResultSet, runs: Sequence[PlannedRun]) -> Dict[str, Dict[str, dict]]:
    """task -> method -> {"seeds", "episodes", "cells": sub-column -> pooled mean ± std} over the
    set's evaluations (the paper's protocol: every episode of every seed together)."""
    table: Dict[str, Dict[str, dict]] = {}
    for run in runs:
        if not run.kept_dir.is_dir():
            continue
        entry = table.setdefault(run.task, {}).setdefault(run.label, {"seeds": [], "cells": {}, "episodes": {}})
        entry["seeds"].append(run.seed)
        for evaluation in result_set.evaluations:
            if not evaluation_done(run.kept_dir, evaluation):
                continue
            for cell, stat in _evaluation_cells(run.kept_dir, evaluation).items():
                entry["cells"].setdefault(cell, []).append(stat)
                entry["episodes"].setdefault(cell, set()).add(stat[2])
    for methods in table.values():
        for entry in methods.values():
            entry["episodes"] = {c: sorted(e) for c, e in entry["episodes"].items()}
            entry["cells"] = {c: pooled(stats) for c, stats in entry["cells"].items()}
    return table


def evaluation_markdown(result_set: ResultSet, table: Mapping[str, Mapping[str, dict]]) -> str:
    columns = {e.name: e.column for e in result_set.evaluations}
    lines = [f"# {result_set.name}: evaluations", "",
             "Each cell: mean ± std over every evaluation episode of every seed (the paper's protocol); "
             "the row says how many seeds and episodes per seed. Columns: " +
             "; ".join(f"`{name}`: {column}" for name, column in columns.items()) + ".", ""]
    for task, methods in table.items():
        cells: List[str] = []
        for entry in methods.values():
            cells += [c for c in entry["cells"] if c not in cells]
        lines += [f"## {task}", "", "| method | " + " | ".join(cells) + " |", "|---|" + "---|" * len(cells)]
        for label, entry in methods.items():
            episodes = sorted({n for c in entry["episodes"].values() for n in c})
            row = [format_cell(entry["cells"][c]) if c in entry["cells"] else "–" for c in cells]
            n = len(entry["seeds"])
            lines.append(f"| {label} ({n} seed{'s' if n > 1 else ''} × {'/'.join(map(str, episodes))} episodes) | "
                         + " | ".join(row) + " |")
        lines.append("")
    return "\n".join(lines)


def write_set_report(result_set: ResultSet, runs: Sequence[PlannedRun], budget: str) -> Dict[str, str]:
    """The set's reports in its budget's ``reports`` folder: per task and metric the convergence
    curves and comparison of :func:`~fsc_torchrl.training.comparison.write_report`
    (``<task>/`` for the first metric, ``<task>/<metric with / as _>/`` for the others), and, for
    a set with evaluations beyond the main one, ``evaluations.md/json`` (each evaluation's
    column per task and method, pooled over seeds and episodes). Methods are the set's labels."""
    from .comparison import load_runs, write_report

    out = result_set.budget(budget).reports
    kept = [r for r in runs if (r.kept_dir / "config.yaml").is_file()]
    if not kept:
        log.warning("result set %s: no kept run yet, no report", result_set.name)
        return {}
    written = {}
    for task in dict.fromkeys(r.task for r in kept):
        planned = [r for r in kept if r.task == task]
        loaded = load_runs([r.kept_dir for r in planned], evaluation=result_set.compare_on)
        for run, plan in zip(loaded, planned):
            run.method = plan.label
        for i, metric in enumerate(result_set.metrics):
            folder = out / task if i == 0 else out / task / metric.replace("/", "_")
            write_report(loaded, folder, metric=metric)
            written[f"{task} {metric}"] = str(folder / "comparison.md")
    if len(result_set.evaluations) == 1:  # the main evaluation only: comparison.md has its columns
        return written
    table = evaluation_table(result_set, kept)
    out.mkdir(parents=True, exist_ok=True)
    (out / "evaluations.md").write_text(evaluation_markdown(result_set, table))
    with open(out / "evaluations.json", "w") as fh:
        json.dump(jsonable({"set": result_set.name, "budget": budget, "table": table}), fh, indent=2)
    written["evaluations"] = str(out / "evaluations.md")
    return written


def plan_markdown(result_set: ResultSet, runs: Sequence[PlannedRun], budget: str) -> str:
    """The plan as a table: run, state, training command."""
    b = result_set.budget(budget)
    lines = [f"result set {result_set.name} ({result_set.describes}), budget={budget}: {len(runs)} runs"
             + (f" (the whole set: about {b.hours} h on the machine the budget is meant for)" if b.hours else ""), ""]
    for run in runs:
        lines.append(f"  {run_state(run, result_set.evaluations):8s} {run.key:45s} "
                     + " ".join(train_overrides(run, b)[:2] + list(run.overrides)))
    return "\n".join(lines)
