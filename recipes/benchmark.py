"""Simulator throughput of a named scene, of a benchmark env with its observations, or of one
training update.

    python recipes/benchmark.py scene=paper2d num_envs=8 steps=50 out=bench.json
    python recipes/benchmark.py env=scoop_balls quality=paper num_envs=1 steps=50 out=bench.json
    python recipes/benchmark.py update=two_step_sd3 experiment=cpu/scoop_balls updates=100 out=update.json

Prints one JSON object (and writes it to ``out`` if given)::

    {"scene", "num_envs", "substeps_per_step", "particles_per_env", "grid", "ms_per_step",
     "env_steps_per_s", "arch", "threads", ...extras}

``scene=<name>`` times the simulator alone (:func:`fsc_torchrl.sim.benchmark.benchmark_scene`,
whose module docstring defines every key); ``env=<name>`` (one of :data:`fsc_torchrl.envs.ENVS`)
times the TorchRL env as a collector steps it, with the same keys plus the env's
(:func:`fsc_torchrl.envs.benchmark.benchmark_env`); ``quality`` is then the env's
``paper``/``small`` preset and ``policy`` (``random``, ``heuristic``) what acts. See conf/benchmark.yaml for the options.

``update=<algo> experiment=<preset>`` (a conf/experiment/ preset, e.g. ``cpu/scoop_balls``) times
one ``Algorithm.update`` against the same math in plain PyTorch, no simulator
(:mod:`fsc_torchrl.training.update_benchmark`, which lists its keys). Options: ``updates`` (timed
updates, a positive integer, default 50), ``seed`` and ``out``. This mode does not go through
Hydra (``experiment`` names a train-config preset, not a group of conf/benchmark.yaml).
"""

import json
import os
import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

UPDATE_OPTIONS = {"update": None, "experiment": None, "updates": "50", "seed": "0", "out": None}


def run(cfg: DictConfig) -> dict:
    """The scene or env benchmark of ``cfg`` (conf/benchmark.yaml)."""
    common = dict(num_envs=cfg.num_envs, steps=cfg.steps, warmup_steps=cfg.warmup_steps, quality=cfg.quality,
                  seed=cfg.seed, arch=cfg.arch, threads=cfg.threads, fast_compile=bool(cfg.fast_compile))
    # imported here: the env benchmark loads torch and TorchRL, the update mode neither benchmark
    if cfg.get("env") is not None:
        from fsc_torchrl.envs.benchmark import benchmark_env

        if cfg.schedule != "auto":
            raise ValueError(f"schedule={cfg.schedule!r} is for scenes; an env uses its task's schedule")
        if cfg.recycle is not True:
            raise ValueError(f"recycle={cfg.recycle!r} is for scenes (scene=paper3d); an env recycles as its task does")
        options = {k: v for k, v in OmegaConf.to_container(cfg.env, resolve=True).items() if k != "task"}
        return benchmark_env(HydraConfig.get().runtime.choices["env"], options=options, policy=cfg.policy, **common)
    if cfg.policy != "random":
        raise ValueError(f"policy={cfg.policy!r} is for envs (env=<name>); a scene steps with the commands "
                         f"of its spec")
    from fsc_torchrl.sim.benchmark import benchmark_scene

    return benchmark_scene(cfg.scene, max_warmup_steps=cfg.max_warmup_steps, schedule=cfg.schedule,
                           recycle=cfg.recycle, **common)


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
