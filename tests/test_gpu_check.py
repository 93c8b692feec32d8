"""recipes/gpu_check.py: its CPU dry run (both schedules on the CPU, tiny benchmarks and a
400-frame training run) writes the whole JSON, and arch=cuda without a GPU stops at once with a
message naming the missing device."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "recipes" / "gpu_check.py"
#: the CPU dry run: every size tiny, one Taichi and one torch thread per process. Two agreement
#: scenes cover both kinds of commands (the spoon's, the walls') and the two-phase coupling, and
#: the benchmark runs the 3D scene: each scene left out saves a compile on both sides (the schedules'
#: agreement itself is tests/test_solver.py's)
DRY_RUN = [
    "arch=cpu", "threads=1", "torch_threads=1", "fast_compile=true", "agreement.steps=3", "agreement.repeat=false",
    "~agreement.scenes.scoop_shared", "~agreement.scenes.balance_small", "~benchmark.scenes.paper2d",
    "benchmark.scenes.paper3d=[1]", "benchmark.steps=3",
    "benchmark.max_warmup_steps=3", "train.total_frames=400", "train.frames_per_batch=200",
    "train.init_random_frames=200", "train.num_envs=4", "train.eval_episodes=2", "train.eval_num_envs=2",
]
AGREEMENT_SCENES = {"scoop_two_phase", "squeeze"}


def run_check(tmp_path, *args, timeout):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, str(SCRIPT), f"out_dir={tmp_path / 'check'}", *args], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA: arch=cuda would run the whole check")
def test_cuda_without_a_gpu_fails_fast_with_a_clear_message(tmp_path):
    start = time.perf_counter()
    proc = run_check(tmp_path, "arch=cuda", timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert time.perf_counter() - start < 60
    assert "no CUDA device for torch" in proc.stderr or "no GPU backend for Taichi" in proc.stderr, proc.stderr
    report = json.loads((tmp_path / "check" / "gpu_check.json").read_text())
    assert report["ok"] is False and report["exit_code"] == 2
    assert report["preflight"]["ok"] is False and report["preflight"]["errors"]
    assert report["phases"] == {}  # nothing long started
    assert not (tmp_path / "check" / "agreement").exists()


@pytest.mark.slow
def test_cpu_dry_run_writes_the_whole_report(tmp_path):
    proc = run_check(tmp_path, *DRY_RUN, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["check"]  # nothing else written into the cwd
    report = json.loads((tmp_path / "check" / "gpu_check.json").read_text())
    assert report["ok"] is True and report["exit_code"] == 0 and report["preflight"]["ok"] is True
    env = report["environment"]
    assert env["taichi_version"] and env["torch_version"] == torch.__version__
    assert env["torch_cuda_available"] is torch.cuda.is_available()
    assert set(report["phases"]) == {"agreement", "benchmark", "train"}
    assert all(p["ok"] and p["wall_s"] > 0 for p in report["phases"].values())

    # agreement: particle_parallel and env_parallel, both on the CPU here, agree within the tolerance
    agreement = report["phases"]["agreement"]
    sides = agreement["sides"]
    assert set(sides) == {"particle_parallel", "env_parallel"}  # agreement.repeat=false
    for side, schedule in (("particle_parallel", "particle_parallel"), ("env_parallel", "env_parallel")):
        assert sides[side]["returncode"] == 0 and sides[side]["runtime_arch"] == "cpu"
        assert set(sides[side]["scenes"]) == AGREEMENT_SCENES
        assert all(s["schedule"] == schedule and s["steps"] == 3 for s in sides[side]["scenes"].values())
    assert sides["particle_parallel"]["scenes"]["scoop_two_phase"]["rigid_coupling"] == "two_phase"
    assert agreement["tolerance"] == {"atol": 1e-4, "driver_atol": 1e-6}
    assert set(agreement["scenes"]) == AGREEMENT_SCENES
    for name, scene in agreement["scenes"].items():
        final = scene["final"]
        assert scene["pass"] and not scene["reasons"], (name, scene)
        assert final["active_particles"] > 0 and final["active_mismatch"] == 0 and final["unstable"] == []
        assert final["max_abs"]["p_x"] <= 1e-4 and scene["first"]["max_abs"]["p_x"] <= 1e-4
    assert {"body_position", "driver_center"} <= set(agreement["scenes"]["scoop_two_phase"]["final"]["max_abs"])
    assert "wall_position" in agreement["scenes"]["squeeze"]["final"]["max_abs"]

    # benchmarks: one recipes/benchmark.py JSON per scene and env count
    bench = report["phases"]["benchmark"]
    assert [(r["scene"], r["num_envs"]) for r in bench["table"]] == [("paper3d", 1)]
    assert all(r["arch"] == "cpu" and r["ms_per_step"] > 0 for r in bench["table"])
    assert all(r["result"]["steps"] == 3 and r["wall_s"] > 0 for r in bench["runs"])

    # the training run's summary
    summary = report["phases"]["train"]["summary"]
    assert summary["frames"] == 400 and summary["updates"] > 0
    assert summary["frames_per_s"] > 0 and isinstance(summary["final_eval_return"], float)
    assert (Path(report["phases"]["train"]["run_dir"]) / "summary.json").exists()
