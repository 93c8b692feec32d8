"""Throughput of a benchmark env with its observations (``recipes/benchmark.py env=<name>``).

Each timed step is ``env.step_and_maybe_reset`` with uniform random actions (``policy="random"``)
or the task's scripted controller (``policy="heuristic"``: on balance it keeps the body up, so
the spout's fluid stays in flight instead of episodes resetting every ~40 steps), as a
collector runs it, so the time includes the task's observation, reward and metrics, the sampled
``fluid_velocity`` field and the resets of finished episodes: what training pays per env step,
where the scene benchmark (:mod:`fsc_torchrl.sim.benchmark`) times the simulator alone.

Timing and the result's keys are the scene benchmark's (:func:`~fsc_torchrl.sim.benchmark.time_steps`,
:func:`~fsc_torchrl.sim.benchmark.benchmark_result`; ``scene`` is the env name) plus ``env``,
``quality`` (the env's ``paper``/``small`` preset), ``policy``, ``observation_dim``,
``fluid_velocity_shape``, ``episodes_ended`` (episodes that ended during the timed steps) and the
scene benchmark's particle counts when timing started (``active_particles_per_env``; with a spout
also ``active_fluid_per_env`` and ``pool_per_env``).
"""

from __future__ import annotations

from typing import Mapping, Optional

import torch

from .. import keys
from ..sim import init_taichi
from ..sim.benchmark import DEFAULT_WARMUP, benchmark_result, particle_counts, time_steps, whole_number
from .base import FluidSolidEnv
from .heuristics import make_heuristic
from .registry import make_task

POLICIES = ("random", "heuristic")  #: the actions an env benchmark steps with


class EnvStepper:
    """One collector step of ``env`` with uniform random actions or its task's heuristic; counts
    the episodes that end."""

    def __init__(self, env: FluidSolidEnv, seed: int, policy: str = "random"):
        self.env = env
        self.generator = torch.Generator().manual_seed(seed)
        self.heuristic = make_heuristic(env) if policy == "heuristic" else None
        self.td = env.reset()
        self.episodes_ended = 0

    def __call__(self) -> None:
        if self.heuristic is not None:
            self.td = self.heuristic(self.td)
        else:
            self.td.set("action", 2.0 * torch.rand(self.env.action_spec.shape, generator=self.generator) - 1.0)
        out, self.td = self.env.step_and_maybe_reset(self.td)
        self.episodes_ended += int(out["next", "done"].sum())


def benchmark_env(name: str, *, options: Optional[Mapping] = None, num_envs: int = 1, steps: int = 50,
                  warmup_steps: Optional[int] = None, quality: Optional[str] = None, seed: int = 0,
                  policy: str = "random", arch: str = "cpu", threads: Optional[int] = None,
                  fast_compile: bool = False) -> dict:
    """Time ``steps`` collector steps of env ``name`` (one of :data:`~fsc_torchrl.envs.ENVS`) on
    ``num_envs`` envs; see the module docstring.

    ``options`` replace entries of ``conf/env/<name>.yaml`` and ``quality`` (``paper`` or
    ``small``) its quality; ``policy`` is one of :data:`POLICIES`; ``warmup_steps=None`` runs
    :data:`DEFAULT_WARMUP` untimed steps. The task and every option are checked, raising a
    ValueError naming the bad value, before Taichi is initialised.
    """
    options = dict(options or {})
    if quality is not None:
        options["quality"] = str(quality)
    num_envs = whole_number("num_envs", num_envs, 1)
    steps = whole_number("steps", steps, 1)
    warmup_steps = DEFAULT_WARMUP if warmup_steps is None else whole_number("warmup_steps", warmup_steps, 0)
    seed = whole_number("seed", seed, 0)
    if policy not in POLICIES:
        raise ValueError(f"unknown policy={policy!r}; valid: {list(POLICIES)}")
    task = make_task(name, **options)  # checks the name, the options and the quality
    init_taichi(arch, threads=threads, fast_compile=fast_compile)
    env = FluidSolidEnv(task, num_envs=num_envs, seed=seed)
    step = EnvStepper(env, seed, policy)
    counts = {}

    def warm_up() -> int:
        for _ in range(warmup_steps):
            step()
        step.episodes_ended = 0  # count the timed steps' episodes only
        counts.update(particle_counts(task.scene, env.solver))  # the state the timed steps start from
        return warmup_steps

    timing = time_steps(step, steps, num_envs=num_envs, warm_up=warm_up)
    return benchmark_result(
        name, env.solver, timing, fast_compile=fast_compile,
        env=name,
        quality=task.config.quality,
        policy=policy,
        observation_dim=int(env.observation_spec[keys.OBSERVATION].shape[-1]),
        fluid_velocity_shape=list(env.observation_spec[keys.FLUID_VELOCITY].shape[1:]),
        episodes_ended=step.episodes_ended,
        **counts,
    )
