"""Shipped controllers: the best trained policy of each task, small enough to live in the package
(``fsc_torchrl/training/pretrained/<task>.pt``), evaluated with
``python recipes/evaluate.py policy=pretrained env_name=<task>`` and drawn with
``python recipes/rollout.py env=<task> policy=pretrained``.

A controller file holds the training run's resolved config (env options, features, networks,
algo), the loss's parameters without its target copies (the acting networks and, for the SD3
family, the critics that pick between the twin actors; any observation statistics live in the
networks' buffers), and where it came from (run, frames, evaluation return). It is rebuilt with
the same :func:`~fsc_torchrl.training.make_algorithm` as a checkpoint.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import List, Optional

import torch
from omegaconf import OmegaConf

from .agent import LoadedAgent, load_agent

CONTROLLERS_DIR = Path(__file__).with_name("pretrained")
CONTROLLER_FILE = "controller.pt"  #: a kept run's controller (training.result_sets), loaded by load_agent
FORMAT = 1
_TARGET_PREFIX = "target_"


def controller_path(name: str, directory: Optional[Path] = None) -> Path:
    return Path(directory or CONTROLLERS_DIR) / f"{name}.pt"


def available_controllers(directory: Optional[Path] = None) -> List[str]:
    """Names (tasks) with a shipped controller."""
    root = Path(directory or CONTROLLERS_DIR)
    return sorted(p.stem for p in root.glob("*.pt")) if root.is_dir() else []


def _acting_state(loss_state: dict) -> dict:
    return {k: v for k, v in loss_state.items() if not k.split(".")[0].startswith(_TARGET_PREFIX)}


def export_controller(checkpoint, name: str, directory: Optional[Path] = None, info: Optional[dict] = None) -> Path:
    """Write the controller of ``checkpoint`` (a run dir, checkpoint folder or state.pt) as
    ``<directory>/<name>.pt`` (atomically); ``info``: provenance to keep with it."""
    agent = load_agent(checkpoint)
    payload = {
        "format": FORMAT,
        "config": OmegaConf.to_container(agent.cfg, resolve=True),
        "loss": _acting_state(agent.algorithm.loss.state_dict()),
        "frames": agent.frames,
        "source": str(agent.checkpoint),
        "info": dict(info or {}),
    }
    path = controller_path(name, directory)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)
    return path


def load_controller(name: str, directory: Optional[Path] = None, device: str = "cpu") -> LoadedAgent:
    """The shipped controller ``name`` as a :class:`~fsc_torchrl.training.LoadedAgent`."""
    path = controller_path(name, directory)
    if not path.is_file():
        raise ValueError(f"no pretrained controller {name!r}; available: {available_controllers(directory)}")
    return load_controller_file(path, device)


def load_controller_file(path, device: str = "cpu", specs=None) -> LoadedAgent:
    """A controller file (:func:`export_controller`) as a :class:`~fsc_torchrl.training.LoadedAgent`
    (``specs``: as :func:`~fsc_torchrl.training.agent.load_agent`'s)."""
    from .agent import agent_from_state

    path = Path(path)
    payload = torch.load(path, map_location=device, weights_only=False)
    if payload.get("format") != FORMAT:
        raise ValueError(f"{path}: unknown controller format {payload.get('format')!r}")
    cfg = OmegaConf.create(payload["config"])
    agent = agent_from_state(cfg, path, int(payload["frames"]), specs=specs, device=device)
    loss = agent.algorithm.loss
    missing, unexpected = loss.load_state_dict(payload["loss"], strict=False)
    bad = [k for k in missing if not k.split(".")[0].startswith(_TARGET_PREFIX)]
    if bad or unexpected:
        raise ValueError(f"{path} does not fit the networks of its config: missing {bad}, unexpected {list(unexpected)}")
    return agent
