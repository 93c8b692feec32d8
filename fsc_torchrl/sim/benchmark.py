"""Throughput of the simulator: the one timing routine and the scene benchmark
(``recipes/benchmark.py scene=<name>``).

:func:`time_steps` times any step function: the first step alone (kernel compilation, or loading
it from Taichi's offline cache), then an untimed warm-up, then ``steps`` timed steps, each
followed by ``ti.sync()`` so that a step's time includes its kernels. The scene benchmark
(:func:`benchmark_scene`) and the env benchmark (:mod:`fsc_torchrl.envs.benchmark`) both time
with it and lay out their results with :func:`benchmark_result`, so their keys mean the same.

A step is one control step of the whole batch (all its substeps). Result keys (those of
:data:`REQUIRED_KEYS`, which every result has, in this order)::

    scene, num_envs, substeps_per_step, particles_per_env, grid, ms_per_step, env_steps_per_s,
    arch, threads, ...extras

``ms_per_step`` is the mean wall time of the timed steps (the timed loop's total over its
steps), ``env_steps_per_s = num_envs * 1000 / ms_per_step``; ``ms_per_step_median`` and
``ms_per_step_min`` are over the individual timed steps, ``ms_per_env_step`` is
``ms_per_step / num_envs`` and ``cpu_per_wall`` is the CPU time of the process over the wall
time of the timed loop: the number of busy threads on average, 1.0 when the work ran serially.
``particles_per_env`` is the particle capacity per env (bodies, drivers, fluid and a spout's
pool). Further extras: ``schedule``, ``sort_every`` (the solver's fluid sort interval, 0: off), ``dt``, ``steps``, ``warmup_steps``, ``compile_s`` (the
first step), ``unstable_envs`` and ``fast_compile``.

The scene benchmark adds ``quality`` (the scene's resolution factor) and
``active_particles_per_env``, the mean number of particles simulated when timing started; scenes
with a spout also ``active_fluid_per_env``, ``pool_per_env`` and ``recycle`` (false: no fluid
leaves, the whole pool is simulated). Scenes with a driver (the spoon)
get a new random action in [-1, 1]^3 every step, as a policy would send; scenes with a spout are
warmed up until the pool has filled (the number of active fluid particles stops growing), so
that the timed steps simulate the full fluid load rather than an emptier start.
"""

from __future__ import annotations

import math
import resource
import statistics
import time
from typing import Callable, Optional, Union

import numpy as np
import taichi as ti

from .materials import Material
from .runtime import init_taichi
from .scenes import get_scene
from .solver import MPMSolver

#: the keys every benchmark result has (in this order, other keys between and after them)
REQUIRED_KEYS = ("scene", "num_envs", "substeps_per_step", "particles_per_env", "grid", "ms_per_step",
                 "env_steps_per_s", "arch", "threads")
#: the keys of :func:`time_steps` that :func:`benchmark_result` places right after ``grid``
RATE_KEYS = ("ms_per_step", "env_steps_per_s", "ms_per_step_median", "ms_per_step_min", "ms_per_env_step",
             "cpu_per_wall")
#: untimed steps after the compile step when the caller does not choose (scenes without a spout, envs)
DEFAULT_WARMUP = 3
#: spout scenes: the automatic warm-up ends after this many steps without a new maximum of active fluid
PLATEAU_PATIENCE = 10


def whole_number(name: str, value, minimum: int) -> int:
    """``value`` as an int; a ValueError naming ``name`` and the value unless it is a whole number
    ``>= minimum`` (``2.5``, ``"two"`` and ``True`` are refused rather than truncated)."""
    try:
        number = int(value)
        valid = not isinstance(value, bool) and number == float(value) and number >= minimum
    except (TypeError, ValueError):
        valid = False
    if not valid:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {name}={value!r}")
    return number


def time_steps(step: Callable[[], None], steps: int, *, num_envs: int,
               warm_up: Union[int, Callable[[], int]] = DEFAULT_WARMUP,
               sync: Callable[[], None] = ti.sync) -> dict:
    """Time ``step``: a first step on its own (its wall time is ``compile_s``), the untimed
    warm-up, then ``steps`` timed steps. Returns the timing keys of a benchmark result::

        ms_per_step, env_steps_per_s, ms_per_step_median, ms_per_step_min, ms_per_env_step,
        cpu_per_wall, steps, warmup_steps, compile_s

    ``warm_up`` is a number of untimed steps, or a function that runs its own warm-up (e.g. until
    a spout's pool has filled) and returns the steps it ran. ``sync`` waits for queued device
    work after every step (Taichi launches kernels asynchronously); a caller timing something
    without Taichi passes a no-op.
    """
    steps = whole_number("steps", steps, 1)
    num_envs = whole_number("num_envs", num_envs, 1)
    start = time.perf_counter()
    step()
    sync()
    compile_s = time.perf_counter() - start
    if callable(warm_up):
        warmup_steps = int(warm_up())
    else:
        warmup_steps = whole_number("warmup_steps", warm_up, 0)
        for _ in range(warmup_steps):
            step()
    sync()

    times = []
    usage_before = resource.getrusage(resource.RUSAGE_SELF)
    loop_start = time.perf_counter()
    for _ in range(steps):
        t = time.perf_counter()
        step()
        sync()
        times.append(time.perf_counter() - t)
    total = time.perf_counter() - loop_start
    usage_after = resource.getrusage(resource.RUSAGE_SELF)
    cpu_s = (usage_after.ru_utime - usage_before.ru_utime) + (usage_after.ru_stime - usage_before.ru_stime)

    ms = 1000.0 * total / steps
    if not (math.isfinite(ms) and ms > 0):
        raise RuntimeError(f"timing failed: {steps} steps took {total!r} s")
    return {
        "ms_per_step": round(ms, 3),
        "env_steps_per_s": round(num_envs * 1000.0 / ms, 2),
        "ms_per_step_median": round(1000.0 * statistics.median(times), 3),
        "ms_per_step_min": round(1000.0 * min(times), 3),
        "ms_per_env_step": round(ms / num_envs, 3),
        "cpu_per_wall": round(cpu_s / total, 2),
        "steps": steps,
        "warmup_steps": warmup_steps,
        "compile_s": round(compile_s, 3),
    }


def benchmark_result(name: str, solver: MPMSolver, timing: dict, *, fast_compile: bool, **extras) -> dict:
    """The result of a benchmark of ``solver`` (its ``scene`` key is ``name``) from the keys of
    :func:`time_steps`: :data:`REQUIRED_KEYS`, the shared extras, then ``extras``."""
    info = solver.describe()
    return {
        "scene": name,
        "num_envs": int(solver.num_envs),
        "substeps_per_step": int(solver.config.substeps),
        "particles_per_env": int(solver.layout.capacity),
        "grid": list(info["grid"]),
        **{key: timing[key] for key in RATE_KEYS},
        "arch": info["arch"],
        "threads": info["threads"],
        "schedule": info["schedule"],
        "sort_every": info["sort_every"],
        "dt": solver.config.dt,
        "steps": timing["steps"],
        "warmup_steps": timing["warmup_steps"],
        "compile_s": timing["compile_s"],
        "unstable_envs": int(solver.unstable.sum()),
        "fast_compile": bool(fast_compile),
        **extras,
    }


def active_fluid(solver: MPMSolver) -> np.ndarray:
    """``[num_envs]`` active fluid particles of every env, from one copy of the particle arrays."""
    particles = solver.particles(env=None)
    return np.sum(particles["active"] & (particles["mat"] == int(Material.FLUID)), axis=1)


class SceneStepper:
    """One control step with the commands a task would send: random spoon actions (scenes with a
    driver) and the spout's reset pose (scenes with a spout)."""

    def __init__(self, spec, solver: MPMSolver, seed: int):
        self.spec, self.solver = spec, solver
        self.rng = np.random.default_rng([seed, 1])  # a stream apart from the initial states' (seed)
        self.spout = spec.spout_commands(solver.num_envs) if spec.has_spout else None

    def __call__(self) -> None:
        if self.spec.has_driver:
            linear, angular = self.spec.driver_commands(self.rng.uniform(-1.0, 1.0, (self.solver.num_envs, 3)))
            self.solver.set_driver_commands(linear, angular)
        if self.spout is not None:
            self.solver.set_spout_commands(*self.spout)
        self.solver.step()


def warm_up_until_pool_fills(solver: MPMSolver, step: Callable[[], None], max_steps: int) -> int:
    """Step until every env's pool is empty or the total active fluid has not grown for
    :data:`PLATEAU_PATIENCE` steps (emission balanced by recycling), at most ``max_steps``;
    returns the steps run."""
    pool = solver.capacity - solver.layout.free_start
    best, since_best, n = -1, 0, 0
    while n < max_steps:
        step()
        n += 1
        counts = active_fluid(solver)
        if np.all(counts >= pool):  # nothing left to emit
            break
        total = int(counts.sum())
        if total > best:
            best, since_best = total, 0
        else:
            since_best += 1
            if since_best >= PLATEAU_PATIENCE:
                break
    return n


def check_quality(quality) -> Optional[float]:
    """A scene's resolution factor: None (the scene's own) or a positive number."""
    if quality is None:
        return None
    try:
        factor = float(quality)
    except (TypeError, ValueError):
        factor = math.nan
    if isinstance(quality, bool) or not (math.isfinite(factor) and factor > 0):
        raise ValueError(f"a scene's quality is a positive resolution factor (or null), got quality={quality!r}")
    return factor


def benchmark_scene(name: str, *, num_envs: int = 1, steps: int = 50, warmup_steps: Optional[int] = None,
                    max_warmup_steps: int = 400, schedule: str = "auto", quality=None, seed: int = 0,
                    arch: str = "cpu", threads: Optional[int] = None, fast_compile: bool = False,
                    recycle: bool = True) -> dict:
    """Time ``steps`` control steps of scene ``name`` (a key of
    :data:`~fsc_torchrl.sim.scenes.SCENES`) on ``num_envs`` envs; see the module docstring.

    ``warmup_steps=None`` warms up automatically (spout scenes: until the pool has filled, at most
    ``max_warmup_steps``; others: :data:`DEFAULT_WARMUP` steps). ``quality`` replaces the scene's
    resolution factor. ``recycle=False`` (spout scenes only) keeps all fluid in the domain, so
    the warm-up empties the pool and the timed steps simulate every pool particle (result key
    ``recycle``). Every option is checked, raising a ValueError naming the bad value, before
    Taichi is initialised (``arch``, ``threads``, ``fast_compile``: :func:`init_taichi`).
    """
    spec = get_scene(name)
    num_envs = whole_number("num_envs", num_envs, 1)
    steps = whole_number("steps", steps, 1)
    warmup_steps = None if warmup_steps is None else whole_number("warmup_steps", warmup_steps, 0)
    max_warmup_steps = whole_number("max_warmup_steps", max_warmup_steps, 1)
    seed = whole_number("seed", seed, 0)
    factor = check_quality(quality)
    if factor is not None:
        spec = spec.with_quality(factor)
    if not isinstance(recycle, bool):
        raise ValueError(f"recycle must be true or false, got recycle={recycle!r}")
    if not recycle:
        if not spec.has_spout:
            raise ValueError(f"recycle=false is for scenes with a spout; scene {name!r} has none")
        spec = spec.without_recycling()
    config = spec.solver_config(schedule)  # checks the schedule and the quality's time step
    rng = np.random.default_rng(seed)
    built = [spec.build(rng) for _ in range(num_envs)]  # NumPy only: a bad quality fails here
    layout = built[0][0]
    init_taichi(arch, threads=threads, fast_compile=fast_compile)
    solver = MPMSolver(layout, config, num_envs=num_envs)
    solver.reset([state for _, state in built])
    step = SceneStepper(spec, solver, seed)
    counts = {}

    def warm_up() -> int:
        if spec.has_spout and warmup_steps is None:
            n = warm_up_until_pool_fills(solver, step, max_warmup_steps)
        else:
            n = DEFAULT_WARMUP if warmup_steps is None else warmup_steps
            for _ in range(n):
                step()
        counts.update(particle_counts(spec, solver))  # the state the timed steps start from
        return n

    timing = time_steps(step, steps, num_envs=num_envs, warm_up=warm_up)
    extras = {"recycle": recycle} if spec.has_spout else {}
    return benchmark_result(name, solver, timing, fast_compile=fast_compile, quality=spec.quality, **extras, **counts)


def particle_counts(spec, solver: MPMSolver) -> dict:
    """``active_particles_per_env`` (mean over envs) and, for a spout scene, ``active_fluid_per_env``
    and ``pool_per_env``, from one copy of the particle arrays."""
    if not spec.has_spout:
        active = solver.particles(env=None)["active"]
        return {"active_particles_per_env": int(round(float(np.mean(active.sum(axis=1)))))}
    fluid = active_fluid(solver)
    free_start = solver.layout.free_start
    return {
        "active_fluid_per_env": [int(c) for c in fluid],
        "pool_per_env": int(solver.capacity - free_start),
        # the bodies' and drivers' particles (all below free_start) are always simulated
        "active_particles_per_env": int(round(float(np.mean(fluid)))) + free_start,
    }
