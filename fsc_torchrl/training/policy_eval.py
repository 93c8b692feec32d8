"""Evaluate a trained checkpoint or a baseline policy (``recipes/evaluate.py``): the paper's
table columns (mean ± std), the estimation bias, a rollout GIF, optionally at the other env
quality than training (64² <-> 128²: two of the resolutions of the paper's Fig. 9 transfer).

Policies: ``trained`` (the checkpoint's actor, deterministic), ``pretrained`` (the controller
shipped for ``env_name``, :mod:`.controllers`), ``heuristic`` (the task family's scripted
controller, :mod:`fsc_torchrl.envs.heuristics`) and ``random`` (uniform actions). Baselines run
on the checkpoint's env when one is given, else on ``env_name``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf, open_dict

from .config import ROLLOUT_FILE
from .environment import EnvSpecs, episode_length, fluid_env, is_gym_env, make_env, residual_config
from .evaluation import EvalResult, run_episodes, save_gif
from .tables import columns_for, jsonable, markdown_table, paper_metrics

POLICIES = ("trained", "pretrained", "heuristic", "random")
AGENT_POLICIES = ("trained", "pretrained")  #: policies that are networks (value estimate, specs)
RESULTS_JSON, RESULTS_MD, VIDEO_FILE = "results.json", "results.md", ROLLOUT_FILE
TRANSFER_JSON, TRANSFER_MD = "transfer.json", "transfer.md"
BASE_GRID = 64  #: grid nodes per axis at resolution factor 1 (the 2D tasks)


@dataclass
class EvalSetup:
    run_cfg: DictConfig  #: the config of the env (and, for ``trained``, the run)
    env: object
    policy: object
    label: str
    q_fn: Optional[object] = None
    gamma: float = 0.99
    frames: Optional[int] = None  #: training frames of the checkpoint
    checkpoint: Optional[str] = None


def _baseline_run_config(env_name: str) -> DictConfig:
    """A minimal run config for a baseline on ``env_name`` (its conf/env file, no features)."""
    from .config import conf_dir

    path = conf_dir() / "env" / f"{env_name}.yaml"
    if not path.is_file():
        raise ValueError(f"unknown env {env_name!r}; valid: {sorted(p.stem for p in path.parent.glob('*.yaml'))}")
    return OmegaConf.create({"env_name": env_name, "env": OmegaConf.load(path), "features": {"kind": "none"},
                             "fedg": {"enabled": False}, "optim": {"gamma": 0.99}})


def _env_options(run_cfg: DictConfig) -> set:
    """The options of the run's env: its config's keys and, for a benchmark task, every field of
    its family's config (a run saved before an option existed still takes it)."""
    options = set(run_cfg.env)
    if not is_gym_env(run_cfg.env):
        import dataclasses

        from ..envs.registry import TASK_FAMILIES

        config_cls, _ = TASK_FAMILIES[run_cfg.env.task]
        options |= {f.name for f in dataclasses.fields(config_cls)}
    return options


def _apply_env_overrides(run_cfg: DictConfig, env_overrides: dict) -> Optional[str]:
    """Set the non-quality env overrides on ``run_cfg.env``; return the quality override."""
    quality = env_overrides.pop("quality", None)
    options = _env_options(run_cfg) if env_overrides else set()
    for key, value in env_overrides.items():
        if key not in options:
            raise ValueError(f"env {run_cfg.env_name!r} has no option {key!r}; options: {sorted(options)}")
        with open_dict(run_cfg.env):
            run_cfg.env[key] = value
    if quality is not None and not is_gym_env(run_cfg.env) and quality == run_cfg.env.quality:
        quality = None  # the training quality: nothing to transfer
    return quality


def build_setup(cfg: DictConfig) -> EvalSetup:
    """Env and policy of an evaluate config (see conf/evaluate.yaml)."""
    if cfg.policy not in POLICIES:
        raise ValueError(f"unknown policy {cfg.policy!r}; valid: {list(POLICIES)}")
    env_overrides = {k: v for k, v in OmegaConf.to_container(cfg.env, resolve=True).items() if v is not None}
    agent = None
    if cfg.policy == "pretrained":
        if cfg.env_name is None:
            from .controllers import available_controllers

            raise ValueError(f"policy=pretrained needs env_name=<task>; shipped: {available_controllers()}")
        from .controllers import load_controller

        agent = load_controller(cfg.env_name, device=cfg.device)
        run_cfg = agent.cfg
    elif cfg.checkpoint is not None:
        from .agent import load_agent

        agent = load_agent(cfg.checkpoint, device=cfg.device)
        run_cfg = agent.cfg
    elif cfg.policy == "trained":
        raise ValueError("policy=trained needs checkpoint=<run dir | checkpoint folder | state.pt>")
    elif cfg.env_name is None:
        raise ValueError(f"policy={cfg.policy} without a checkpoint needs env_name=<env> (e.g. env_name=scoop_balls)")
    else:
        run_cfg = _baseline_run_config(cfg.env_name)
    quality = _apply_env_overrides(run_cfg, env_overrides)
    if cfg.policy not in AGENT_POLICIES and run_cfg.get("residual") is not None:
        with open_dict(run_cfg):  # a baseline acts on the task itself, not as a residual of the heuristic
            run_cfg.residual.base = "none"
    if not is_gym_env(run_cfg.env):
        from ..sim import init_taichi

        init_taichi(cfg.arch, cfg.threads, fast_compile=bool(cfg.fast_compile))
    num_envs = min(int(cfg.num_envs), int(cfg.episodes))
    env = make_env(run_cfg, num_envs=num_envs, seed=int(cfg.seed), device=cfg.device, quality=quality)
    gamma = float(cfg.gamma if cfg.gamma is not None else run_cfg.optim.gamma)
    if cfg.policy in AGENT_POLICIES:
        specs = EnvSpecs.from_env(env, episode_length(run_cfg.env))
        if specs.observation_dim != agent.specs.observation_dim:
            raise ValueError(f"the checkpoint's networks read {agent.specs.observation_dim}-D observations but this "
                             f"env gives {specs.observation_dim}-D ones (features={run_cfg.features.kind})")
        prefix = "pretrained " if cfg.policy == "pretrained" else ""
        scale = residual_config(run_cfg)
        residual = "" if scale is None else f", residual x{scale:g} of the heuristic"
        return EvalSetup(run_cfg, env, agent.policy, label=f"{prefix}{run_cfg.algo.name} ({agent.frames} frames{residual})",
                         q_fn=agent.algorithm.q_value, gamma=gamma, frames=agent.frames, checkpoint=str(agent.checkpoint))
    if cfg.policy == "heuristic":
        base = fluid_env(env)
        if base is None:
            raise ValueError(f"policy=heuristic: env {run_cfg.env_name!r} has no scripted controller")
        from ..envs.heuristics import make_heuristic

        policy = make_heuristic(base)
    else:
        from torchrl.envs.utils import RandomPolicy

        policy = RandomPolicy(env.action_spec)
    return EvalSetup(run_cfg, env, policy, label=cfg.policy, gamma=gamma,
                     checkpoint=None if agent is None else str(agent.checkpoint))


def evaluate(cfg: DictConfig, write: bool = True) -> dict:
    """Run the evaluation of ``cfg``; return the results and (``write``) write results.json,
    results.md and rollout.gif to ``cfg.out_dir``."""
    torch.set_num_threads(int(cfg.torch_threads))
    torch.manual_seed(int(cfg.seed))  # the random policy draws from torch's global generator
    setup = build_setup(cfg)
    run_cfg = setup.run_cfg
    steps = int(run_cfg.env.max_steps)
    render = int(cfg.video_width) if write and cfg.video and fluid_env(setup.env) is not None else None
    result = run_episodes(setup.env, setup.policy, int(cfg.episodes), max_steps=steps, gamma=setup.gamma,
                          q_fn=setup.q_fn, render_width=render, frame_every=int(cfg.video_every))
    results = results_dict(cfg, setup, result)
    if not write:
        setup.env.close(raise_if_closed=False)
        return results
    out_dir = Path(cfg.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / RESULTS_JSON, "w") as fh:
        json.dump(jsonable(results), fh, indent=2)
    (out_dir / RESULTS_MD).write_text(results_markdown(results))
    if result.frames:
        results["video"] = str(save_gif(result.frames, out_dir / VIDEO_FILE, cfg.fps))
    setup.env.close(raise_if_closed=False)
    return results


def evaluate_transfer(cfg: DictConfig) -> dict:
    """Resolution transfer (paper Fig. 9): evaluate at every simulation resolution factor of
    ``cfg.resolutions`` (``env.resolution``; the fluid field stays on the training quality's grid),
    each into ``out_dir/resolution_<r>/``, then write ``transfer.json`` and ``transfer.md`` (the
    task's paper columns per resolution) to ``out_dir``."""
    resolutions = [float(r) for r in cfg.resolutions]
    if not resolutions:
        raise ValueError("resolutions is empty: list the simulation resolution factors to evaluate at, e.g. [1, 2, 3, 4]")
    rows, per_resolution = [], {}
    for r in resolutions:
        sub = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
        sub.env.resolution = r
        sub.resolutions = None
        sub.out_dir = str(Path(cfg.out_dir) / f"resolution_{r:g}")
        results = evaluate(sub)
        label = f"{round(BASE_GRID * r)}² (×{r:g})"
        rows.append((label, results["paper_metrics"]))
        per_resolution[f"{r:g}"] = {"grid": round(BASE_GRID * r), "episodes": results["episodes"],
                                    "paper_metrics": results["paper_metrics"], "return": results["return"],
                                    "metrics": results["metrics"]}
    # the run's fields are the same in every resolution's results: read them from the last
    transfer = {"env": results["env"], "label": results["label"], "checkpoint": results["checkpoint"],
                "training_quality": results["training_quality"], "episodes": results["episodes"],
                "resolutions": per_resolution}
    out_dir = Path(cfg.out_dir)
    with open(out_dir / TRANSFER_JSON, "w") as fh:
        json.dump(jsonable(transfer), fh, indent=2)
    lines = [f"# {results['env']}: {results['label']} at other simulation resolutions (paper Fig. 9)", "",
             f"Trained at quality {results['training_quality']}; the fluid field observed on that quality's grid at every "
             f"resolution. {results['episodes']} episodes per resolution without exploration noise; mean ± std over episodes.",
             "", markdown_table(rows, first_column="Simulation grid")]
    (out_dir / TRANSFER_MD).write_text("\n".join(lines))
    return transfer


def _stat(values: np.ndarray) -> dict:
    return {"mean": float(np.mean(values)), "std": float(np.std(values))}


def results_dict(cfg: DictConfig, setup: EvalSetup, result: EvalResult) -> dict:
    run_cfg = setup.run_cfg
    env_cfg = run_cfg.env
    out = {
        "env": run_cfg.env_name, "policy": cfg.policy, "label": setup.label, "checkpoint": setup.checkpoint,
        "training_frames": setup.frames, "episodes": result.episodes,
        "quality": None if is_gym_env(env_cfg) else (cfg.env.get("quality") or env_cfg.quality),
        "training_quality": None if is_gym_env(env_cfg) else env_cfg.quality,
        "features": run_cfg.features.kind,
        # what the evaluation changed of the run's env (e.g. shape: Table 3's transfer)
        "env_overrides": {k: v for k, v in OmegaConf.to_container(cfg.env, resolve=True).items() if v is not None},
        "paper_metrics": paper_metrics(run_cfg.env_name, result),
        "return": _stat(result.returns), "episode_length": _stat(result.lengths),
        "metrics": {k: _stat(v) for k, v in result.metrics.items()},
        "per_episode": {"return": result.returns.tolist(), "length": result.lengths.tolist(),
                        **{k: v.tolist() for k, v in result.metrics.items()}},
    }
    if result.q_bias is not None:
        out["estimation_bias"] = {"gamma": setup.gamma, "mean": float(result.q_bias.mean()),
                                  "std": float(result.q_bias.std()),
                                  "initial_state": _stat(result.q_bias_initial),
                                  "q_estimate": _stat(result.q_values), "mc_return": _stat(result.mc_returns)}
    return out


def results_markdown(results: dict) -> str:
    stats = dict(results["paper_metrics"])
    if "estimation_bias" in results:
        bias = results["estimation_bias"]
        stats["Q bias"] = {"mean": bias["mean"], "std": bias["std"]}
    quality = f", quality {results['quality']}" if results.get("quality") else ""
    changed = "".join(f", {k} {v}" for k, v in results.get("env_overrides", {}).items() if k != "quality")
    lines = [f"# {results['env']}: {results['label']}{quality}{changed}", "",
             f"{results['episodes']} episodes without exploration noise; mean ± std over episodes. Columns: "
             + ", ".join(c for c, _ in columns_for(results["env"]))
             + ("; Q bias = Q(s,a) - discounted Monte-Carlo return (paper Fig. 6)." if "estimation_bias" in results else "."),
             "", markdown_table([(results["label"], stats)])]
    return "\n".join(lines)
