"""Simulator throughput of a named scene, of a benchmark env with its observations, or of one
training update.

    python recipes/benchmark.py scene=paper2d num_envs=8 steps=50 out=bench.json
    python recipes/benchmark.py env=scoop_balls quality=paper num_envs=1 steps=50 out=bench.json
    python recipes/benchmark.py update=two_step_sd3 experiment=cpu/scoop_balls updates=100 out=update.json

Prints one JSON object (and writes it to ``out`` if given)::

    {"scene", "num_envs", "substeps_per_step", "particles_per_env", "grid", "ms_per_step",
     "env_steps_per_s", "arch", "threads", ...extras}

A step is one control step of the whole batch (all its substeps). ``ms_per_step`` is the mean
wall time of the timed steps, ``env_steps_per_s = num_envs * 1000 / ms_per_step``. The first
step (kernel compilation, or loading it from Taichi's offline cache) and the warm-up steps are
not timed. Scenes with a driver (the spoon) get a new random action in [-1, 1]^3 every step, as
a policy would send; scenes with a spout are warmed up until the pool has filled (the number of
active fluid particles stops growing), then timed. See conf/benchmark.yaml for the keys.

``particles_per_env`` is the particle capacity per env (bodies, drivers, fluid and the spout's
pool); ``active_particles_per_env`` the mean number simulated when timing started. Extras:
``ms_per_step_median``/``_min`` over the timed steps, ``ms_per_env_step``, ``schedule``,
``cpu_per_wall`` (CPU time of the process over wall time: the number of busy threads, 1.0 when
the work ran serially), ``warmup_steps``, ``compile_s`` (the first step), ``unstable_envs`` and,
for spout scenes, ``active_fluid_per_env`` and ``pool_per_env``.

With ``env=<name>`` (one of :data:`fsc_torchrl.envs.ENVS`) the TorchRL env is timed instead: each
step is ``env.step_and_maybe_reset`` with uniform random actions, as a collector would run it, so
the time includes the task's observation, reward and metrics, the sampled ``fluid_velocity`` field
and the resets of finished episodes. ``quality`` is then the env's ``paper``/``small`` preset and
``scene`` reports the env name; extras ``env``, ``observation_dim``, ``fluid_velocity_shape`` and
``episodes_ended``.

With ``update=<algo>`` (any algo, ppo included) and ``experiment=<preset>`` (a conf/experiment/ preset,
e.g. ``cpu/scoop_balls`` or ``paper/scoop_balls``) one ``Algorithm.update`` is timed on random
replay rows of the preset's shapes, interleaved with the same math in plain PyTorch
(:mod:`fsc_torchrl.training.update_benchmark`); no simulator runs. Keys: ``ms_per_update``
(median), ``updates_per_s``, ``plain_ms_per_update``, ``ratio`` (ours / plain), ``obs_dim``,
``action_dim``, ``hidden``, ``batch_size``, ``target_samples``, ``torch_threads`` and a few
extras. Options: ``updates`` (timed updates, a positive integer, default 50), ``seed`` and
``out``. This mode does not go through Hydra (``experiment`` names a train-config preset, not a
group of conf/benchmark.yaml).
"""

import json
import math
import os
import resource
import statistics
import sys
import time

import hydra
import numpy as np
import taichi as ti
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from fsc_torchrl.sim import MPMSolver, init_taichi
from fsc_torchrl.sim.materials import Material
from fsc_torchrl.sim.scenes import SCENES, get_scene

REQUIRED_KEYS = ("scene", "num_envs", "substeps_per_step", "particles_per_env", "grid", "ms_per_step",
                 "env_steps_per_s", "arch", "threads")
DEFAULT_WARMUP = 3  # untimed steps after the compile step, scenes without a spout
PLATEAU_PATIENCE = 10  # spout scenes: warm-up ends after this many steps without a new maximum


def active_fluid(solver: MPMSolver) -> np.ndarray:
    """Active fluid particles per env."""
    counts = []
    for b in range(solver.num_envs):
        p = solver.particles(b)
        counts.append(int(np.sum(p["active"] & (p["mat"] == int(Material.FLUID)))))
    return np.array(counts)


class Stepper:
    """One control step with the commands a task would send (random spoon actions, the spout's
    pose)."""

    def __init__(self, spec, solver: MPMSolver, seed: int):
        self.spec, self.solver = spec, solver
        self.rng = np.random.default_rng([seed, 1])
        self.spout = spec.spout_commands(solver.num_envs) if spec.has_spout else None

    def __call__(self) -> None:
        if self.spec.has_driver:
            lin, ang = self.spec.driver_commands(self.rng.uniform(-1.0, 1.0, (self.solver.num_envs, 3)))
            self.solver.set_driver_commands(lin, ang)
        if self.spout is not None:
            self.solver.set_spout_commands(*self.spout)
        self.solver.step()


def warm_up(spec, solver: MPMSolver, step, warmup_steps, max_steps: int) -> tuple:
    """Run the untimed warm-up; returns ``(steps run, active fluid per env or None)``."""
    if not spec.has_spout:
        n = DEFAULT_WARMUP if warmup_steps is None else int(warmup_steps)
        for _ in range(n):
            step()
        return n, None
    pool = solver.capacity - solver.layout.free_start
    if warmup_steps is not None:
        for _ in range(int(warmup_steps)):
            step()
        return int(warmup_steps), active_fluid(solver)
    best, since_best, n = -1, 0, 0
    counts = active_fluid(solver)
    while n < max_steps:
        step()
        n += 1
        counts = active_fluid(solver)
        total = int(counts.sum())
        if np.all(counts >= pool):  # every pool is empty: nothing left to emit
            break
        if total > best:
            best, since_best = total, 0
        else:
            since_best += 1
            if since_best >= PLATEAU_PATIENCE:  # emission balanced by recycling
                break
    return n, counts


def timed_steps(step, steps: int) -> tuple:
    """Run ``step`` ``steps`` times; ``(per-step seconds, total seconds, CPU seconds)``."""
    times = []
    r0 = resource.getrusage(resource.RUSAGE_SELF)
    t_start = time.perf_counter()
    for _ in range(steps):
        t = time.perf_counter()
        step()
        ti.sync()
        times.append(time.perf_counter() - t)
    total = time.perf_counter() - t_start
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu_s = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return times, total, cpu_s


def timing_keys(times, total: float, cpu_s: float, num_envs: int) -> dict:
    ms = 1000.0 * total / len(times)
    if not math.isfinite(ms):
        raise RuntimeError("timing failed")
    return {
        "ms_per_step": round(ms, 3),
        "env_steps_per_s": round(num_envs * 1000.0 / ms, 2),
        "ms_per_step_median": round(1000.0 * statistics.median(times), 3),
        "ms_per_step_min": round(1000.0 * min(times), 3),
        "ms_per_env_step": round(ms / num_envs, 3),
        "cpu_per_wall": round(cpu_s / total, 2),  # busy threads on average (CPU): 1.0 = serial
    }


def run_env(cfg: DictConfig, name: str) -> dict:
    """Time benchmark env ``name`` (observations included), see the module docstring. Its
    options are ``cfg.env`` (conf/env/<name>.yaml with overrides); ``cfg.quality`` replaces the
    env's quality."""
    import torch

    from fsc_torchrl.envs import make_env

    if cfg.schedule != "auto":
        raise ValueError(f"schedule={cfg.schedule!r} is for scenes; an env uses its task's schedule")
    init_taichi(cfg.arch, threads=cfg.threads, fast_compile=bool(cfg.get("fast_compile", False)))
    options = {k: v for k, v in OmegaConf.to_container(cfg.env, resolve=True).items() if k != "task"}
    if cfg.get("quality") is not None:
        options["quality"] = str(cfg.quality)
    num_envs = int(cfg.num_envs)
    env = make_env(name, num_envs=num_envs, seed=int(cfg.seed), **options)
    generator = torch.Generator().manual_seed(int(cfg.seed))
    state = {"td": env.reset(), "ended": 0}

    def step():
        td = state["td"]
        td.set("action", 2.0 * torch.rand(env.action_spec.shape, generator=generator) - 1.0)
        out, state["td"] = env.step_and_maybe_reset(td)
        state["ended"] += int(out["next", "done"].sum())

    t0 = time.perf_counter()
    step()
    ti.sync()
    compile_s = time.perf_counter() - t0
    n_warm = DEFAULT_WARMUP if cfg.warmup_steps is None else int(cfg.warmup_steps)
    for _ in range(n_warm):
        step()
    state["ended"] = 0
    times, total, cpu_s = timed_steps(step, int(cfg.steps))
    solver = env.solver
    info = solver.describe()
    result = {
        "scene": name,
        "num_envs": num_envs,
        "substeps_per_step": int(solver.config.substeps),
        "particles_per_env": int(solver.layout.capacity),
        "grid": list(info["grid"]),
        **timing_keys(times, total, cpu_s, num_envs),
        "arch": info["arch"],
        "threads": info["threads"],
        "env": name,
        "quality": env.task.config.quality,
        "observation_dim": int(env.observation_spec["observation"].shape[-1]),
        "fluid_velocity_shape": list(env.observation_spec["fluid_velocity"].shape[1:]),
        "schedule": info["schedule"],
        "dt": solver.config.dt,
        "steps": int(cfg.steps),
        "warmup_steps": n_warm,
        "compile_s": round(compile_s, 3),
        "episodes_ended": state["ended"],
        "unstable_envs": int(solver.unstable.sum()),
        "fast_compile": bool(cfg.get("fast_compile", False)),
    }
    assert set(REQUIRED_KEYS) <= set(result)
    return result


def run(cfg: DictConfig) -> dict:
    if cfg.get("env") is not None:
        return run_env(cfg, HydraConfig.get().runtime.choices["env"])
    if cfg.scene not in SCENES:
        raise ValueError(f"unknown scene {cfg.scene!r}; valid: {sorted(SCENES)}")
    if int(cfg.num_envs) < 1 or int(cfg.steps) < 1:
        raise ValueError("num_envs and steps must be >= 1")
    spec = get_scene(cfg.scene)
    if cfg.get("quality") is not None:
        spec = spec.with_quality(float(cfg.quality))
    init_taichi(cfg.arch, threads=cfg.threads, fast_compile=bool(cfg.get("fast_compile", False)))

    rng = np.random.default_rng(int(cfg.seed))
    built = [spec.build(rng) for _ in range(int(cfg.num_envs))]
    layout = built[0][0]
    config = spec.solver_config(cfg.schedule)
    solver = MPMSolver(layout, config, num_envs=int(cfg.num_envs))
    solver.reset([s for _, s in built])
    step = Stepper(spec, solver, int(cfg.seed))

    t0 = time.perf_counter()
    step()
    ti.sync()
    compile_s = time.perf_counter() - t0
    n_warm, counts = warm_up(spec, solver, step, cfg.warmup_steps, int(cfg.max_warmup_steps))
    ti.sync()

    times, total, cpu_s = timed_steps(step, int(cfg.steps))
    info = solver.describe()
    result = {
        "scene": cfg.scene,
        "num_envs": int(cfg.num_envs),
        "substeps_per_step": int(config.substeps),
        "particles_per_env": int(layout.capacity),
        "grid": list(info["grid"]),
        **timing_keys(times, total, cpu_s, int(cfg.num_envs)),
        "arch": info["arch"],
        "threads": info["threads"],
        # extras
        "schedule": info["schedule"],
        "dt": config.dt,
        "quality": spec.quality,
        "steps": int(cfg.steps),
        "warmup_steps": n_warm,
        "compile_s": round(compile_s, 3),
        "unstable_envs": int(solver.unstable.sum()),
        "fast_compile": bool(cfg.get("fast_compile", False)),
    }
    if counts is not None:
        result["active_fluid_per_env"] = [int(c) for c in counts]
        result["pool_per_env"] = int(solver.capacity - layout.free_start)
        result["active_particles_per_env"] = int(round(float(np.mean(counts)))) + layout.free_start
    else:
        result["active_particles_per_env"] = int(round(float(np.mean(
            [np.sum(solver.particles(b)["active"]) for b in range(solver.num_envs)]))))
    assert set(REQUIRED_KEYS) <= set(result)
    return result


UPDATE_OPTIONS = {"update": None, "experiment": None, "updates": "50", "seed": "0", "out": None}


def write_result(result: dict, out) -> None:
    """Print ``result`` as one JSON line and write it to ``out`` (if given)."""
    print(json.dumps(result), flush=True)
    if out:
        path = os.path.abspath(str(out))
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        with open(path, "w") as f:
            f.write(json.dumps(result, indent=2) + "\n")


def update_main(argv) -> None:
    """``update=<algo> experiment=<preset> [updates=N] [seed=S] [out=FILE]``: time one update."""
    from fsc_torchrl.training.update_benchmark import benchmark_update, check_arguments

    options = dict(UPDATE_OPTIONS)
    for arg in argv:
        key, sep, value = arg.partition("=")
        if not sep or key not in options:
            raise SystemExit(f"benchmark update mode: unknown argument {arg!r}; valid: "
                             f"{', '.join(k + '=...' for k in options)}")
        options[key] = value
    if options["experiment"] is None:
        raise SystemExit("benchmark update mode needs experiment=<preset>, e.g. experiment=cpu/scoop_balls")
    try:
        updates = check_arguments(options["update"], options["experiment"], options["updates"])
        seed = int(options["seed"])
    except ValueError as err:
        raise SystemExit(f"benchmark update mode: {err}") from None
    result = benchmark_update(options["update"], options["experiment"], updates, seed=seed)
    write_result(result, options["out"])


@hydra.main(version_base=None, config_path="../conf", config_name="benchmark")
def main(cfg: DictConfig) -> None:
    write_result(run(cfg), cfg.out)


if __name__ == "__main__":
    if any(arg.startswith("update=") for arg in sys.argv[1:]):
        sys.exit(update_main(sys.argv[1:]))
    sys.exit(main())
