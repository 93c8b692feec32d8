"""Result sets (fsc_torchrl.training.result_sets, recipes/reproduce.py): the plan of a set, the
states of its runs, pooling over seeds and episodes, bad sets, and a whole set trained,
evaluated, kept, re-evaluated from its kept controller and reported on Pendulum."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from fsc_torchrl.training.config import conf_dir
from fsc_torchrl.training.result_sets import (Evaluation, PlannedRun, check_presets, evaluation_table, execute,
                                              result_set_from_config, run_state, write_set_report)
from fsc_torchrl.training.tables import pooled


def _set(tmp_path, **changes):
    data = {
        "name": "demo", "describes": "a test set",
        "groups": [
            {"tasks": ["squeeze_double_walls", "scoop_balls"], "methods": {"a": ["algo=td3"], "b": ["algo=sd3"]},
             "seeds": [0, 1]},
            {"tasks": ["scoop_balls"], "methods": {"long": ["algo=ppo"]}, "seeds": {"paper": []}},
        ],
        "metrics": ["eval/return"],
        "budgets": {
            name: {"experiment": "cpu_500k", "seeds": [0], "episodes": 4, "root": str(tmp_path / name / "root"),
                   "kept": str(tmp_path / name / "kept"), "reports": str(tmp_path / name / "reports"),
                   "overrides": ["eval.episodes=2"]}
            for name in ("cpu", "paper")},
    }
    data.update(changes)
    return result_set_from_config(OmegaConf.create(data))


def test_plan_is_seed_major_with_per_budget_seeds(tmp_path):
    rs = _set(tmp_path)
    keys = [r.key for r in rs.plan("cpu")]
    assert keys == ["squeeze_double_walls:a:0", "squeeze_double_walls:b:0", "scoop_balls:a:0", "scoop_balls:b:0",
                    "scoop_balls:long:0",  # the group's seeds name no cpu entry: the budget's seeds
                    "squeeze_double_walls:a:1", "squeeze_double_walls:b:1", "scoop_balls:a:1", "scoop_balls:b:1"]
    assert "scoop_balls:long:0" not in [r.key for r in rs.plan("paper")]  # seeds {paper: []}
    run = rs.plan("cpu")[0]
    assert run.overrides == ("algo=td3", "eval.episodes=2")  # the method's, then the budget's
    assert run.run_dir == tmp_path / "cpu" / "root" / "squeeze_double_walls" / "a" / "seed0"
    assert run.kept_dir == tmp_path / "cpu" / "kept" / "squeeze_double_walls" / "a" / "seed0"
    assert [r.key for r in rs.plan("cpu", only=["scoop_balls:b:1", "scoop_balls:a:0"])] == [
        "scoop_balls:a:0", "scoop_balls:b:1"]  # the set's order


def test_bad_sets_and_selections_are_named(tmp_path):
    rs = _set(tmp_path)
    with pytest.raises(ValueError, match="no budget 'gpu'.*'cpu', 'paper'"):
        rs.plan("gpu")
    with pytest.raises(ValueError, match=r"\['scoop_balls:c:0'\] not in result set 'demo'"):
        rs.plan("cpu", only=["scoop_balls:c:0"])
    with pytest.raises(ValueError, match=r"unknown task\(s\) \['scoop_ball'\]"):
        _set(tmp_path, groups=[{"tasks": ["scoop_ball"], "methods": {"a": ["algo=td3"]}}])
    with pytest.raises(ValueError, match="'algo' is not a key=value override"):
        _set(tmp_path, groups=[{"tasks": ["scoop_balls"], "methods": {"a": ["algo"]}}])
    with pytest.raises(ValueError, match="compare_on='evaluation_256' must name one of its evaluations"):
        _set(tmp_path, compare_on="evaluation_256")
    with pytest.raises(ValueError, match="compare_on='cube' must name one of its evaluations without overrides"):
        _set(tmp_path, compare_on="cube", evaluations={"cube": {"overrides": ["env.shape=cube"]}})
    assert _set(tmp_path).compare_on == "evaluation"
    assert _set(tmp_path, compare_on="more", evaluations={"more": {"episodes": 256}}).compare_on == "more"
    with pytest.raises(ValueError, match="budget 'cpu' lacks \\['kept'\\]"):
        _set(tmp_path, budgets={"cpu": {"experiment": "cpu_500k", "seeds": [0], "episodes": 4, "root": "r",
                                        "reports": "p"}})


def test_check_presets_names_the_run_and_the_problem(tmp_path):
    rs = _set(tmp_path, groups=[{"tasks": ["balance_cube"], "methods": {"a": ["algo=td3"]}}])
    with pytest.raises(ValueError, match="run balance_cube:a:0: no preset experiment=cpu_500k/balance_cube"):
        check_presets(rs, rs.plan("cpu"), "cpu")
    rs = _set(tmp_path, groups=[{"tasks": ["scoop_balls"], "methods": {"ppo_fedg": ["algo=ppo", "fedg=on"]}}])
    with pytest.raises(ValueError, match="run scoop_balls:ppo_fedg:0 \\(budget=cpu\\).*(FEDG|fedg)"):
        check_presets(rs, rs.plan("cpu"), "cpu")


def test_run_states(tmp_path):
    run = PlannedRun("scoop_balls", "a", 0, (), tmp_path / "root", tmp_path / "kept")
    evaluations = (Evaluation("evaluation"), Evaluation("cube"))
    assert run_state(run, evaluations) == "train"
    (run.run_dir / "checkpoints" / "ckpt_000000001000").mkdir(parents=True)
    assert run_state(run, evaluations) == "resume"
    (run.run_dir / "summary.json").write_text(json.dumps({"frames": 900, "total_frames": 1000, "interrupted": True}))
    assert run_state(run, evaluations) == "resume"  # stopped early: continue it
    (run.run_dir / "summary.json").write_text(json.dumps({"frames": 1000, "total_frames": 1000, "interrupted": False}))
    assert run_state(run, evaluations) == "evaluate"
    for name in ("evaluation", "cube"):
        (run.kept_dir / name).mkdir(parents=True)
    (run.kept_dir / "evaluation" / "results.json").write_text("{}")
    assert run_state(run, evaluations) == "evaluate"  # one evaluation still missing
    (run.kept_dir / "cube" / "transfer.json").write_text("{}")
    assert run_state(run, evaluations) == "kept"
    shutil.rmtree(run.run_dir)  # a later machine: only the kept files
    (run.kept_dir / "summary.json").write_text("{}")
    more = evaluations + (Evaluation("cross"),)
    assert run_state(run, more) == "blocked"  # an evaluation added later, nothing to run it on
    (run.kept_dir / "controller.pt").write_bytes(b"")
    assert run_state(run, more) == "evaluate"


def test_a_blocked_run_is_skipped_and_named_at_the_end(tmp_path, monkeypatch):
    """A kept run without a controller cannot take a new evaluation: the others still run, then
    the set run fails naming it."""
    rs = _set(tmp_path, evaluations={"evaluation": {}, "cube": {"overrides": ["env.max_steps=50"]}})
    runs = [r for r in rs.plan("cpu") if r.task == "scoop_balls" and r.label in ("a", "b") and r.seed == 0]
    for run in runs:
        (run.kept_dir / "evaluation").mkdir(parents=True)
        (run.kept_dir / "evaluation" / "results.json").write_text("{}")
        (run.kept_dir / "summary.json").write_text("{}")
    (runs[1].kept_dir / "controller.pt").write_bytes(b"")
    calls = []
    monkeypatch.setattr("fsc_torchrl.training.result_sets._recipe", lambda name, overrides: calls.append((name, overrides)))
    with pytest.raises(RuntimeError, match=r"runs \['scoop_balls:a:0'\] could not be evaluated"):
        execute(rs, runs, "cpu")
    assert [name for name, _ in calls] == ["evaluate"]  # the cube evaluation of the run with a controller
    assert f"checkpoint={runs[1].kept_dir}" in calls[0][1]


def test_pooled_is_the_statistic_of_all_episodes_together():
    rng = np.random.default_rng(0)
    parts = [rng.normal(loc, scale, size=n) for loc, scale, n in ((3.0, 1.0, 7), (5.0, 2.0, 20), (-1.0, 0.5, 4))]
    got = pooled([(float(p.mean()), float(p.std()), len(p)) for p in parts])
    everything = np.concatenate(parts)
    assert got["mean"] == pytest.approx(everything.mean(), rel=1e-12)
    assert got["std"] == pytest.approx(everything.std(), rel=1e-12)
    assert pooled([(None, None, 3)]) == {"mean": None, "std": None}


def _write_eval(folder: Path, mean: float, std: float, episodes: int, column="Keep Time"):
    folder.mkdir(parents=True)
    folder.joinpath("results.json").write_text(json.dumps(
        {"episodes": episodes, "paper_metrics": {column: {"mean": mean, "std": std}}}))


def test_evaluation_table_pools_seeds_per_evaluation_and_resolution(tmp_path):
    rs = _set(tmp_path, groups=[{"tasks": ["balance_ball"], "methods": {"fedg_on": ["fedg=on"]}, "seeds": [0, 1]}],
              evaluations={"evaluation": {}, "cube": {"column": "Keep Time", "title": "cube"},
                           "transfer": {"column": "Keep Time", "title": "at"}})
    runs = rs.plan("cpu")
    for run, (m, s, n) in zip(runs, [(100.0, 10.0, 4), (200.0, 20.0, 12)]):
        _write_eval(run.kept_dir / "cube", m, s, n)
        (run.kept_dir / "transfer").mkdir()
        run.kept_dir.joinpath("transfer", "transfer.json").write_text(json.dumps({"resolutions": {
            "1": {"grid": 64, "episodes": n, "paper_metrics": {"Keep Time": {"mean": m, "std": s}},
                  "return": {"mean": 0, "std": 0}},
            "2": {"grid": 128, "episodes": n, "paper_metrics": {"Keep Time": {"mean": m / 2, "std": s}},
                  "return": {"mean": 0, "std": 0}}}}))
    entry = evaluation_table(rs, runs)["balance_ball"]["fedg_on"]
    assert entry["seeds"] == [0, 1]
    assert entry["cells"]["cube"] == pooled([(100.0, 10.0, 4), (200.0, 20.0, 12)])
    assert entry["cells"]["cube"]["mean"] == pytest.approx(175.0)
    assert entry["cells"]["at 2x (128²)"]["mean"] == pytest.approx(87.5)
    assert entry["episodes"]["cube"] == [4, 12]


def test_every_shipped_result_set_plans_and_composes():
    for path in sorted((conf_dir() / "results").glob("*.yaml")):
        rs = result_set_from_config(OmegaConf.load(path))
        assert rs.name == path.stem
        for budget in rs.budgets:
            runs = rs.plan(budget)
            assert runs, f"{path.name} budget={budget} plans no run"
            assert len({r.key for r in runs}) == len(runs)
    rs = result_set_from_config(OmegaConf.load(conf_dir() / "results" / "table2.yaml"))
    check_presets(rs, [r for r in rs.plan("cpu") if r.seed == 0 and r.task == "scoop_balls"], "cpu")


@pytest.mark.slow  # three recipe subprocesses: ~40 s alone
def test_a_set_trains_evaluates_keeps_and_reports(tmp_path):
    """A Pendulum run through the real recipes; then an evaluation added to the set runs on the
    kept run from its controller, with the checkpoints gone (seeds are pooled in the tests above)."""
    budget = {"experiment": "cpu", "seeds": [0], "episodes": 2, "root": str(tmp_path / "root"),
              "kept": str(tmp_path / "kept"), "reports": str(tmp_path / "reports"),
              "overrides": ["collector.total_frames=400", "collector.init_random_frames=200",
                            "eval.every_frames=200", "eval.episodes=1", "checkpoint.every_frames=400", "replay.size=400"]}
    data = {"name": "tiny", "groups": [{"tasks": ["pendulum"], "methods": {"td3": ["algo=td3"]}}],
            "metrics": ["eval/return", "eval/q_bias"], "budgets": {"cpu": budget}}
    rs = result_set_from_config(OmegaConf.create(data))
    runs = rs.plan("cpu")
    check_presets(rs, runs, "cpu")
    execute(rs, runs, "cpu")
    for run in runs:
        assert run_state(run, rs.evaluations) == "kept"
        assert (run.kept_dir / "controller.pt").is_file() and (run.kept_dir / "summary.json").is_file()
        assert not (run.kept_dir / "checkpoints").exists()
        assert json.loads((run.kept_dir / "evaluation" / "results.json").read_text())["episodes"] == 2
    report = write_set_report(rs, runs, "cpu")
    text = (tmp_path / "reports" / "pendulum" / "comparison.md").read_text()
    assert "td3 (seeds 0)" in text and "Reward, all episodes (mean ± std)" in text
    assert (tmp_path / "reports" / "pendulum" / "eval_q_bias" / "convergence_pendulum.png").is_file()
    assert "evaluations" not in report  # only the main evaluation: comparison.md has it

    for run in runs:
        shutil.rmtree(run.run_dir)  # a new machine: only the checkout's kept files
    data["evaluations"] = {"evaluation": {}, "longer": {"overrides": ["env.max_steps=50"], "episodes": 3}}
    rs = result_set_from_config(OmegaConf.create(data))
    assert [run_state(r, rs.evaluations) for r in runs] == ["evaluate"]
    execute(rs, runs, "cpu")
    for run in runs:
        longer = json.loads((run.kept_dir / "longer" / "results.json").read_text())
        assert longer["episodes"] == 3 and longer["episode_length"]["mean"] == 50
    write_set_report(rs, runs, "cpu")
    table = json.loads((tmp_path / "reports" / "evaluations.json").read_text())["table"]
    assert table["pendulum"]["td3"]["episodes"]["longer"] == [3]
    assert "td3 (1 seed × 2/3 episodes)" in (tmp_path / "reports" / "evaluations.md").read_text()


@pytest.mark.slow  # a Hydra multirun of two training jobs through the joblib launcher (~40 s)
def test_sweep_preset_runs_through_the_joblib_launcher_and_reports(tmp_path):
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    sweep = tmp_path / "sweep"
    cmd = [sys.executable, str(root / "recipes" / "train.py"), "-m", "experiment=sweep/pendulum", "seed=0,1", "algo=td3",
           "collector.total_frames=400", "collector.init_random_frames=200", "eval.every_frames=200",
           "eval.episodes=1", "checkpoint.every_frames=400", "replay.size=400", f"hydra.sweep.dir={sweep}"]
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Joblib" in proc.stdout + proc.stderr  # the launcher ran the jobs
    for seed in (0, 1):
        summary = json.loads((sweep / "pendulum" / "td3" / f"seed{seed}" / "summary.json").read_text())
        assert summary["frames"] == 400 and not summary["interrupted"]
    report = tmp_path / "report"
    subprocess.run([sys.executable, str(root / "recipes" / "report.py"), f"runs=[{sweep}/pendulum/*/*]",
                    f"out_dir={report}"], cwd=tmp_path, check=True, capture_output=True, timeout=300)
    assert "td3 (seeds 0,1)" in (report / "comparison.md").read_text()
