"""A trained policy back from a checkpoint, with the config of the run that trained it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictModuleBase

from .algorithms import Algorithm, make_algorithm
from .checkpoint import load_checkpoint, resolve_checkpoint
from .environment import EnvSpecs, specs_from_config


@dataclass
class LoadedAgent:
    cfg: DictConfig  #: the training run's config
    algorithm: Algorithm  #: its loss (trained and target networks) and value estimate
    policy: TensorDictModuleBase  #: acting policy, no exploration noise (FEDG: the task policy in evaluation)
    checkpoint: Path
    frames: int
    specs: EnvSpecs  #: the specs the networks were built for


def load_agent(checkpoint, *, specs: Optional[EnvSpecs] = None, device: str = "cpu") -> LoadedAgent:
    """Rebuild the networks of the run that wrote ``checkpoint`` (a run dir, a checkpoint folder
    or its state.pt) and load their trained weights. A controller file, or a directory without
    checkpoints that holds one as ``controller.pt`` (a kept run of a result set), loads that.

    ``specs``: the specs of the env the agent will act in (default: the training env's, from its
    config); a different observation size raises a ValueError.
    """
    from .checkpoint import STATE_FILE, list_checkpoints
    from .controllers import CONTROLLER_FILE, load_controller_file

    given = Path(checkpoint)
    controller = given / CONTROLLER_FILE if given.is_dir() and not list_checkpoints(given) else given
    if controller.is_file() and controller.suffix == ".pt" and controller.name != STATE_FILE:
        return load_controller_file(controller, device, specs=specs)  # a clear error if it is not one
    path = resolve_checkpoint(checkpoint)
    state = load_checkpoint(path, map_location=device)
    cfg = OmegaConf.create(state["config"])
    agent = agent_from_state(cfg, path, int(state["counters"]["frames"]), specs=specs, device=device)
    agent.algorithm.load_state_dict(state["algorithm"])
    return agent


def agent_from_state(cfg: DictConfig, path: Path, frames: int, *, specs: Optional[EnvSpecs] = None,
                     device: str = "cpu") -> LoadedAgent:
    """The untrained networks of run config ``cfg`` and its acting policy (load the weights
    into ``agent.algorithm`` next)."""
    cfg.device = device
    trained = specs_from_config(cfg)
    if specs is not None and specs.observation_dim != trained.observation_dim:
        raise ValueError(f"the agent of {path} was trained on {trained.observation_dim}-D observations "
                         f"(env {cfg.env_name}, features={cfg.features.kind}) but this env gives {specs.observation_dim}-D ones")
    algorithm = make_algorithm(cfg, specs or trained)
    policy = algorithm.policy
    if cfg.fedg.enabled:
        from ..modules import FEDGGuideSelector

        policy = FEDGGuideSelector(policy, cfg.fedg.guide_prob, subgoal_atol=(specs or trained).fedg_subgoal_atol(cfg.fedg))
    return LoadedAgent(cfg=cfg, algorithm=algorithm, policy=policy, checkpoint=path, frames=int(frames),
                       specs=specs or trained)
