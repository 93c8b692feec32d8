"""Named scenes match their specification; the shared timing routine reports consistent fields;
the benchmark recipe runs end to end and names bad options before simulating."""

import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from fsc_torchrl.sim.benchmark import REQUIRED_KEYS, benchmark_result, time_steps
from fsc_torchrl.sim.materials import Material
from fsc_torchrl.sim.scenes import SCENES, SpoonGeometry, get_scene, make_scene, spoon_points

REPO = Path(__file__).resolve().parents[1]
KEYS = {"scene", "num_envs", "substeps_per_step", "particles_per_env", "grid", "ms_per_step", "env_steps_per_s",
        "arch", "threads"}
#: every key of a scene result (no spout) and of an env result, as the recipe has always written them
TIMING_KEYS = ["ms_per_step", "env_steps_per_s", "ms_per_step_median", "ms_per_step_min", "ms_per_env_step",
               "cpu_per_wall", "steps", "warmup_steps", "compile_s"]
SCENE_RESULT_KEYS = KEYS | set(TIMING_KEYS) | {"schedule", "sort_every", "dt", "quality", "unstable_envs", "fast_compile",
                                               "active_particles_per_env"}
ENV_RESULT_KEYS = KEYS | set(TIMING_KEYS) | {"schedule", "sort_every", "dt", "quality", "unstable_envs", "fast_compile", "env",
                                             "observation_dim", "fluid_velocity_shape", "episodes_ended", "policy",
                                             "active_particles_per_env"}


def _counts(layout, state):
    fluid = int(np.sum(state.active & (state.material == int(Material.FLUID))))
    return fluid, [b.n_particles for b in layout.bodies], [d.n_particles for d in layout.drivers]


def _cfl(layout, config):
    return layout.fluid.sound_speed * config.dt / layout.domain.dx


def test_paper2d_matches_the_authors_scene():
    layout, state, config = make_scene("paper2d", seed=0)
    assert layout.domain.res == (128, 128)
    fluid, balls, drivers = _counts(layout, state)
    assert abs(fluid - 24000) <= 0.05 * 24000
    assert len(balls) == 5 and all(abs(n - 200) <= 0.2 * 200 for n in balls)
    assert len(drivers) == 1 and abs(drivers[0] - 1536) <= 0.15 * 1536
    assert config.dt == pytest.approx(2e-4) and config.substeps == 40
    assert config.gravity == (0.0, -60.0) and config.max_grid_speed == 10.0
    assert _cfl(layout, config) <= 0.6
    # balls at (0.2 + 0.15 k, 0.33), density 1.8: mass = density * area
    for k, (off, body) in enumerate(zip(layout.body_offsets, layout.bodies)):
        x = state.x[off:off + body.n_particles]
        assert np.allclose(x.mean(axis=0), (0.2 + 0.15 * k, 0.33), atol=1e-4)
        assert state.mass[off:off + body.n_particles].sum() == pytest.approx(1.8 * math.pi * 0.02**2, rel=1e-4)
    # spoon starts at (p, 0.94), p in [0.05, 0.6], moving down at 3
    assert 0.05 <= state.driver_center[0, 0] <= 0.6 and state.driver_center[0, 1] == pytest.approx(0.94)
    assert np.allclose(state.driver_velocity[0], (0.0, -3.0))
    # the two slabs move horizontally at |a| <= 2
    v = state.v[layout.free_start:][state.active[layout.free_start:]]
    assert np.all(v[:, 1] == 0) and np.all(np.abs(v[:, 0]) <= 2.0)


def test_small2d_is_a_quarter_of_paper2d():
    layout, state, config = make_scene("small2d", seed=0)
    assert layout.domain.res == (64, 64)
    fluid, balls, drivers = _counts(layout, state)
    assert abs(fluid - 6000) <= 0.05 * 6000
    assert 5500 <= state.active.sum() <= 7000
    assert len(balls) == 5 and all(abs(n - 50) <= 0.2 * 50 for n in balls)
    assert abs(drivers[0] - 384) <= 0.15 * 384
    assert config.dt * config.substeps == pytest.approx(make_scene("paper2d")[2].control_dt)
    assert _cfl(layout, config) <= 0.6


def test_paper3d_layout():
    layout, state, config = make_scene("paper3d", seed=0)
    assert layout.domain.res == (80, 48, 32)
    assert len(layout.bodies) == 2 and all(abs(b.n_particles - 700) <= 0.1 * 700 for b in layout.bodies)
    assert layout.capacity - layout.free_start >= 20000  # room for the whole pool
    assert not state.active[layout.free_start:].any()  # the pool starts empty
    assert len(layout.spouts) == 1 and layout.spouts[0].spacing == pytest.approx(0.01)
    # fluid is recycled before it reaches a wall (else it would film the walls, never leaving)
    (lo, hi), dom = layout.fluid_region, layout.domain
    assert all(l > w for l, w in zip(lo[:2], dom.interior_lo[:2])) and all(h < w for h, w in zip(hi[:2], dom.interior_hi[:2]))
    assert lo[1] < state.spout_center[0, 1]  # ... but not the fluid leaving the spout
    assert (lo[2], hi[2]) == (0.17, 0.47)  # the authors' slab in z
    assert np.allclose(state.spout_direction[0], (math.cos(1.5), math.sin(1.5), 0.0), atol=1e-6)
    assert state.spout_speed[0] == pytest.approx(20.0) and state.spout_radius[0] == pytest.approx(0.06)
    assert config.dt == pytest.approx(2e-4) and config.substeps == 20
    assert _cfl(layout, config) <= 0.6


@pytest.mark.parametrize("name", sorted(SCENES))
def test_every_seed_gives_the_same_layout(name):
    l0, s0, _ = make_scene(name, seed=0)
    l1, s1, _ = make_scene(name, seed=1)
    assert l0 == l1
    if get_scene(name).has_driver:
        assert not np.allclose(s0.x, s1.x)


def test_unknown_scene_lists_the_valid_names():
    with pytest.raises(ValueError, match="paper2d.*paper3d.*small2d"):
        make_scene("paper4d", seed=0)


def test_spoon_points_fill_the_u_and_leave_the_cavity_empty():
    geom = SpoonGeometry()
    pts = spoon_points(1536)
    assert abs(len(pts) - 1536) <= 0.02 * 1536
    (clo, chi) = geom.cavity
    inside = np.all((pts > np.array(clo) + 1e-9) & (pts < np.array(chi) - 1e-9), axis=1)
    assert not inside.any()
    L, W, D, t = geom.handle_length, geom.cavity_width, geom.cavity_depth, geom.thickness
    assert pts[:, 0].min() >= 0 and pts[:, 0].max() <= L + W + 2 * t
    assert pts[:, 1].max() <= 0 and pts[:, 1].min() >= -(D + t)
    assert geom.area == pytest.approx(t * (L + W + 2 * (D + t)))
    # all four pieces are populated, including the handle, which starts at the origin
    assert np.sum(pts[:, 0] < L) > 0.1 * len(pts)


def test_benchmark_recipe_end_to_end(tmp_path):
    cmd = [sys.executable, str(REPO / "recipes" / "benchmark.py"), "scene=small2d", "num_envs=2", "steps=2",
           "warmup_steps=1", "fast_compile=true", "out=bench/small2d.json"]
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    printed = json.loads(proc.stdout.strip().splitlines()[-1])
    written = json.loads((tmp_path / "bench" / "small2d.json").read_text())
    assert printed == written
    assert set(printed) == SCENE_RESULT_KEYS
    assert printed["scene"] == "small2d" and printed["num_envs"] == 2 and printed["substeps_per_step"] == 20
    assert printed["steps"] == 2 and printed["warmup_steps"] == 1
    assert printed["active_particles_per_env"] == printed["particles_per_env"]  # no spout: all simulated
    assert printed["grid"] == [64, 64] and printed["particles_per_env"] > 5000
    assert printed["ms_per_step"] > 0 and printed["env_steps_per_s"] > 0
    assert printed["arch"] == "cpu" and printed["threads"] >= 1 and printed["unstable_envs"] == 0
    assert not (tmp_path / ".hydra").exists() and not list(tmp_path.rglob("*.log"))  # Hydra did not litter


def test_benchmark_recipe_times_an_env_with_its_observations(tmp_path):
    cmd = [sys.executable, str(REPO / "recipes" / "benchmark.py"), "env=scoop_balls", "quality=small", "num_envs=2",
           "steps=3", "warmup_steps=0", "fast_compile=true", "out=env.json"]
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    printed = json.loads((tmp_path / "env.json").read_text())
    assert set(printed) == ENV_RESULT_KEYS  # the scene benchmark's keys and the env's
    assert printed["env"] == printed["scene"] == "scoop_balls" and printed["quality"] == "small"
    assert printed["grid"] == [64, 64] and printed["fluid_velocity_shape"] == [2, 64, 64]
    assert printed["observation_dim"] == 26 and printed["num_envs"] == 2 and printed["steps"] == 3
    assert printed["env_steps_per_s"] == pytest.approx(2 * 1000.0 / printed["ms_per_step"], rel=1e-2)


# -- the shared timing routine (a fake step without Taichi: sync is a no-op) ---------------------------


def _counting_step(calls, seconds=0.002):
    def step():
        calls["step"] += 1
        time.sleep(seconds)
    return step


def test_time_steps_runs_compile_warm_up_and_timed_steps_and_reports_consistent_fields():
    calls = {"step": 0, "sync": 0}
    sync = lambda: calls.__setitem__("sync", calls["sync"] + 1)
    timing = time_steps(_counting_step(calls), 4, num_envs=3, warm_up=2, sync=sync)
    assert list(timing) == TIMING_KEYS
    # the compile step, 2 warm-up steps, 4 timed steps; a sync after the first step, the warm-up
    # and every timed step
    assert calls == {"step": 1 + 2 + 4, "sync": 1 + 1 + 4}
    assert timing["steps"] == 4 and timing["warmup_steps"] == 2
    assert 0 < timing["ms_per_step_min"] <= timing["ms_per_step_median"]
    assert timing["ms_per_step_min"] <= timing["ms_per_step"]  # the mean also counts the loop itself
    assert timing["env_steps_per_s"] == pytest.approx(3 * 1000.0 / timing["ms_per_step"], rel=1e-2)
    assert timing["ms_per_env_step"] == pytest.approx(timing["ms_per_step"] / 3, rel=1e-2)
    assert timing["compile_s"] >= 0 and timing["cpu_per_wall"] >= 0


def test_time_steps_reports_the_steps_a_custom_warm_up_ran():
    calls = {"step": 0}
    step = _counting_step(calls, seconds=0.0)

    def warm_up():
        for _ in range(5):
            step()
        return 5

    timing = time_steps(step, 1, num_envs=1, warm_up=warm_up, sync=lambda: None)
    assert timing["warmup_steps"] == 5 and timing["steps"] == 1 and calls["step"] == 1 + 5 + 1
    assert timing["ms_per_step_min"] == timing["ms_per_step_median"]  # one timed step


@pytest.mark.parametrize("steps", [0, 2.5, "two"])
def test_time_steps_names_a_bad_step_count_before_stepping(steps):
    calls = {"step": 0}
    with pytest.raises(ValueError, match=re.escape(f"steps={steps!r}")):
        time_steps(_counting_step(calls), steps, num_envs=1, sync=lambda: None)
    assert calls["step"] == 0


def test_benchmark_result_lays_out_the_required_keys_then_the_extras():
    solver = SimpleNamespace(num_envs=2, config=SimpleNamespace(substeps=20, dt=4e-4),
                             layout=SimpleNamespace(capacity=6679), unstable=np.array([False, True]),
                             describe=lambda: {"grid": (64, 64), "arch": "cpu", "threads": 1,
                                               "schedule": "env_parallel", "sort_every": 0})
    timing = time_steps(_counting_step({"step": 0}, seconds=0.0), 2, num_envs=2, warm_up=0, sync=lambda: None)
    result = benchmark_result("small2d", solver, timing, fast_compile=True, quality=1.0)
    assert set(result) == SCENE_RESULT_KEYS - {"active_particles_per_env"}
    assert [k for k in result if k in REQUIRED_KEYS] == list(REQUIRED_KEYS)
    assert list(result)[-1] == "quality"  # the caller's extras come last
    assert result["scene"] == "small2d" and result["grid"] == [64, 64] and result["unstable_envs"] == 1
    assert result["particles_per_env"] == 6679 and result["substeps_per_step"] == 20 and result["dt"] == 4e-4
    assert all(result[k] == timing[k] for k in TIMING_KEYS)


@pytest.mark.parametrize("args, message", [
    (["scene=paper4d"], "unknown scene 'paper4d'"),
    (["scene=small2d", "num_envs=0"], "num_envs=0"),
    (["scene=small2d", "steps=2.5"], "steps=2.5"),
    (["scene=small2d", "quality=small"], "quality='small'"),
    (["env=scoop_balls", "quality=huge"], "unknown quality 'huge'"),
    (["env=scoop_balls", "schedule=particle_parallel"], "schedule='particle_parallel'"),
    (["env=balance_ball", "policy=greedy"], "unknown policy='greedy'"),
    (["scene=paper3d", "policy=heuristic"], "policy='heuristic' is for envs"),
    (["scene=small2d", "recycle=false"], "recycle=false is for scenes with a spout; scene 'small2d'"),
    (["scene=paper3d", "recycle=maybe"], "recycle must be true or false, got recycle='maybe'"),
    (["env=balance_ball", "recycle=false"], "recycle=False is for scenes"),
])
def test_benchmark_recipe_names_the_bad_option_before_simulating(tmp_path, monkeypatch, args, message):
    # in-process through Hydra's compose (a subprocess per case cost ~15 s of imports); Taichi
    # must not be started before the error: init_taichi raises here if it is
    from hydra import compose, initialize_config_dir
    from hydra.core.hydra_config import HydraConfig

    import fsc_torchrl.envs.benchmark as env_benchmark
    import fsc_torchrl.sim.benchmark as scene_benchmark

    def no_taichi(*_, **__):
        raise AssertionError("Taichi was initialised before the bad option was reported")

    monkeypatch.setattr(scene_benchmark, "init_taichi", no_taichi)
    monkeypatch.setattr(env_benchmark, "init_taichi", no_taichi)
    monkeypatch.chdir(tmp_path)
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base=None):
        cfg = compose("benchmark", overrides=[*args, "out=bench.json"], return_hydra_config=True)
        HydraConfig.instance().set_config(cfg)
        try:
            with pytest.raises(ValueError, match=re.escape(message)):
                _benchmark_recipe().run(cfg)
        finally:
            HydraConfig.instance().cfg = None  # no Hydra run state left for other tests
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]


def test_benchmark_command_line_reports_a_bad_option_without_starting_taichi(tmp_path):
    proc = _benchmark(tmp_path, "scene=small2d", "num_envs=0", "out=bench.json")
    assert proc.returncode != 0 and "num_envs=0" in proc.stderr, proc.stderr[-3000:]
    assert "Starting on arch" not in proc.stdout + proc.stderr  # Taichi was never initialised
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]


UPDATE_KEYS = {"ms_per_update", "updates_per_s", "plain_ms_per_update", "ratio", "obs_dim", "action_dim", "hidden",
               "batch_size", "target_samples", "torch_threads"}


def _benchmark(tmp_path, *args):
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, str(REPO / "recipes" / "benchmark.py"), *args], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=240)


@pytest.mark.parametrize("algo", ["two_step_sd3", "sac"])
def test_benchmark_recipe_times_an_update_against_plain_pytorch(tmp_path, algo):
    proc = _benchmark(tmp_path, f"update={algo}", "experiment=cpu/scoop_balls", "updates=2", "out=bench/update.json")
    assert proc.returncode == 0, proc.stderr[-3000:]
    written = json.loads((tmp_path / "bench" / "update.json").read_text())
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == written
    assert UPDATE_KEYS <= set(written)
    assert written["update"] == algo and written["updates"] == 2 and written["torch_threads"] == 1
    assert written["obs_dim"] == 58 and written["action_dim"] == 3 and written["hidden"] == [128, 128]
    assert written["batch_size"] == 128 and written["target_samples"] == 10
    assert written["ratio"] == pytest.approx(written["ms_per_update"] / written["plain_ms_per_update"], rel=1e-2)
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == ["update.json"]  # nothing else written


def test_benchmark_recipe_times_a_ppo_minibatch_step_against_plain_pytorch(tmp_path):
    # PPO's update: one minibatch gradient step of update_on_policy (algo.minibatch_size rows)
    proc = _benchmark(tmp_path, "update=ppo", "experiment=cpu/scoop_balls", "updates=2", "out=update.json")
    assert proc.returncode == 0, proc.stderr[-3000:]
    written = json.loads((tmp_path / "update.json").read_text())
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == written
    assert UPDATE_KEYS <= set(written)
    assert written["update"] == "ppo" and written["updates"] == 2 and written["torch_threads"] == 1
    assert written["obs_dim"] == 58 and written["action_dim"] == 3 and written["hidden"] == [128, 128]
    assert written["batch_size"] == 64 and written["num_steps"] == 0  # conf/algo/ppo.yaml minibatch_size
    assert written["ratio"] == pytest.approx(written["ms_per_update"] / written["plain_ms_per_update"], rel=1e-2)
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == ["update.json"]


def test_ppo_benchmark_rows_are_what_the_collector_and_gae_write():
    import torch

    from fsc_torchrl.training import compose_config, make_algorithm, specs_from_config
    from fsc_torchrl.training.update_benchmark import _minibatches, on_policy_rows

    cfg = compose_config(["experiment=cpu/scoop_balls", "algo=ppo", "network.hidden=[16,16]"])
    specs = specs_from_config(cfg)
    torch.manual_seed(0)
    algorithm = make_algorithm(cfg, specs)
    rows = on_policy_rows(algorithm, specs.observation_dim, num_rows=200)
    keys = algorithm.loss.tensor_keys
    assert rows.batch_size == (200,)
    for key in ("observation", "action", "loc", "scale", keys.sample_log_prob, keys.advantage, keys.value_target,
                ("next", "observation"), ("next", "reward"), ("next", "terminated")):
        assert key in rows.keys(True), key
    # the stored log-probability is the policy's at the stored action; recomputed from a float32
    # action within 1e-3 of the box's bound, tanh's inverse loses ~1e-4 (seen at 12 of 40 seeds)
    dist = algorithm.policy.get_dist(rows.select("observation"))
    torch.testing.assert_close(dist.log_prob(rows["action"]), rows[keys.sample_log_prob], rtol=1e-4, atol=5e-4)
    minibatches = _minibatches(rows, 64, 5, torch.Generator().manual_seed(0))
    assert [len(b) for b in minibatches] == [64] * 5
    first_epoch = torch.cat([b["observation"] for b in minibatches[:3]])
    assert len(torch.unique(first_epoch, dim=0)) == 192  # without replacement within a pass


def _benchmark_recipe():
    """recipes/benchmark.py as a module (its update mode is a plain function of argv)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("benchmark_recipe", REPO / "recipes" / "benchmark.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("args, message", [
    (["update=dqn", "experiment=cpu/scoop_balls"], "unknown update='dqn'"),
    (["update=td3", "experiment=cpu/nowhere"], "unknown experiment='cpu/nowhere'"),
    (["update=td3", "experiment=cpu/scoop_balls", "updates=0"], "updates='0'"),
    (["update=td3", "experiment=cpu/scoop_balls", "updates=2.5"], "updates='2.5'"),
    (["update=td3", "experiment=cpu/scoop_balls", "updatez=3"], "unknown argument 'updatez=3'"),
])
def test_benchmark_update_mode_names_the_bad_value(tmp_path, monkeypatch, args, message):
    # in-process (a subprocess per case cost ~15 s of imports); the command line is checked below
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit, match=re.escape(message)):
        _benchmark_recipe().update_main(args)
    assert not list(tmp_path.iterdir())


def test_benchmark_command_line_routes_update_mode_and_its_errors(tmp_path):
    proc = _benchmark(tmp_path, "update=td3", "experiment=cpu/scoop_balls", "updatez=3")
    assert proc.returncode != 0 and "unknown argument 'updatez=3'" in proc.stderr
    assert not list(tmp_path.iterdir())


def test_env_benchmark_with_the_heuristic_keeps_the_balance_pool_in_flight():
    from fsc_torchrl.envs.benchmark import benchmark_env

    result = benchmark_env("balance_ball", num_envs=2, steps=3, warmup_steps=30, policy="heuristic", seed=3,
                           fast_compile=True)
    assert result["policy"] == "heuristic" and result["episodes_ended"] == 0  # the ball stays up
    assert result["pool_per_env"] == 2500 and all(0 < n <= 2500 for n in result["active_fluid_per_env"])
    assert result["observation_dim"] == 17 and result["fluid_velocity_shape"] == [3, 40, 24, 16]


def test_scene_benchmark_without_recycling_simulates_the_whole_pool():
    from fsc_torchrl.sim.benchmark import benchmark_scene

    result = benchmark_scene("paper3d", quality=0.5, steps=1, recycle=False, max_warmup_steps=60, fast_compile=True)
    assert result["recycle"] is False
    assert result["active_fluid_per_env"] == [result["pool_per_env"]] == [2500]  # the pool emptied: all in the domain
    assert result["warmup_steps"] < 60  # it stopped because the pool was empty, not at the cap
