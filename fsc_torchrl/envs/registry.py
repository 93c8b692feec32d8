"""Env names, their Hydra configs (``conf/env/<name>.yaml``) and :func:`make_env`."""

import dataclasses
import os
from pathlib import Path
from typing import Optional

from omegaconf import OmegaConf

from .balance import BalanceConfig, BalanceTask
from .base import FluidSolidEnv
from .music import MusicConfig, MusicTask
from .scoop import ScoopConfig, ScoopTask
from .squeeze import SqueezeConfig, SqueezeTask
from .transport import TransportConfig, TransportTask

#: task family -> (config dataclass, task class); a conf/env file names its family as ``task``.
#: Each task class names its env qualities (``QUALITIES``) and its scripted baseline
#: (``heuristic_name``, a key of :data:`fsc_torchrl.envs.heuristics.HEURISTICS`).
TASK_FAMILIES = {
    "balance": (BalanceConfig, BalanceTask),
    "music": (MusicConfig, MusicTask),
    "scoop": (ScoopConfig, ScoopTask),
    "squeeze": (SqueezeConfig, SqueezeTask),
    "transport": (TransportConfig, TransportTask),
}

#: every registered env name (each has conf/env/<name>.yaml)
ENVS = ("scoop_balls", "scoop_target_balls", "squeeze_double_walls", "squeeze_single_wall", "squeeze_target_balls",
        "balance_ball", "balance_double_ball", "balance_cube", "balance_cross", "balance_octahedron",
        "transport_x", "transport_3d", "music_single", "music_double")


def conf_dir() -> Path:
    """The project's ``conf/`` folder (``FSC_TORCHRL_CONF`` overrides it)."""
    path = Path(os.environ.get("FSC_TORCHRL_CONF", Path(__file__).resolve().parents[2] / "conf"))
    if not (path / "env").is_dir():
        raise FileNotFoundError(f"no env configs under {path}/env: install the project from its repository "
                                f"(pip install -e .) or set FSC_TORCHRL_CONF to its conf/ folder")
    return path


def env_config(name: str, **overrides) -> dict:
    """The task config of env ``name``: ``conf/env/<name>.yaml`` with ``overrides`` applied."""
    if name not in ENVS:
        raise ValueError(f"unknown env {name!r}; valid: {list(ENVS)}")
    cfg = OmegaConf.to_container(OmegaConf.load(conf_dir() / "env" / f"{name}.yaml"), resolve=True)
    family = cfg.pop("task")
    config_cls, _ = TASK_FAMILIES[family]
    valid = {f.name for f in dataclasses.fields(config_cls)}
    unknown = sorted(set(overrides) - valid)
    if unknown:
        raise ValueError(f"unknown option(s) {unknown} for env {name!r}; valid: {sorted(valid)}")
    cfg.update(overrides)
    return {"task": family, **cfg}


def make_task(name: str, **overrides):
    cfg = env_config(name, **overrides)
    config_cls, task_cls = TASK_FAMILIES[cfg.pop("task")]
    fields = {f.name: f for f in dataclasses.fields(config_cls)}
    kwargs = {k: (tuple(v) if isinstance(v, list) else v) for k, v in cfg.items() if k in fields}
    return task_cls(config_cls(**kwargs))


def make_env(name: str, num_envs: int = 1, device="cpu", seed: Optional[int] = None, **overrides) -> FluidSolidEnv:
    """A batched TorchRL env of benchmark ``name`` (see :data:`ENVS`).

    ``overrides`` replace entries of ``conf/env/<name>.yaml`` (e.g. ``quality="paper"``); an
    unknown name or option raises a ValueError listing the valid ones.
    """
    return FluidSolidEnv(make_task(name, **overrides), num_envs=num_envs, device=device, seed=seed)
