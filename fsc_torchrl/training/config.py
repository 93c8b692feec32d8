"""The train config: the names a user and a script rely on, its checks, and composing it
outside a Hydra app (tests, notebooks) with the same result as ``recipes/train.py``.

A train config is resolved once (:func:`finalize_config`): the ``${now:...}`` of ``run_dir`` is
fixed, the Hydra group choices are recorded under ``choices`` and the ``hydra`` node is dropped.
That resolved config is what ``<run_dir>/config.yaml`` holds and what a resumed run reuses.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Iterable, Optional, Sequence

from omegaconf import DictConfig, OmegaConf, open_dict

#: every algo of conf/algo/
ALGOS = ("td3", "sd3", "two_step_sd3", "n_step_sd3", "2sd3", "sac", "sac_retrace", "ppo", "ppo_tdlambda", "trpo")
#: algo families: how an algo acts and learns
DETERMINISTIC, STOCHASTIC, ON_POLICY = "deterministic", "stochastic", "on_policy"
#: fedg.baseline: the reward baselines of Fig. 13 (None: the task reward, with or without FEDG)
REWARD_BASELINES = (None, "curriculum", "reward_merge")
#: the noises of a deterministic actor (conf/exploration/)
EXPLORATIONS = ("pink", "white", "ou")
#: the exploration of sac and ppo: their stochastic policy's own samples, no added noise
POLICY_SAMPLING = "policy"
#: ``kind`` of conf/features/auto.yaml and conf/exploration/auto.yaml, the defaults: resolved per
#: env and algo by :func:`finalize_config`
AUTO = "auto"
LOGGER_BACKENDS = ("csv", "wandb", "tensorboard")
#: config groups whose choice a resumed run must keep
GROUPS = ("env", "algo", "exploration", "fedg", "features", "logger", "collector", "experiment")
#: the choice of a group that runs written before the group existed were trained with
OLDER_RUNS_CHOICES = {"collector": "local"}
CONFIG_FILE = "config.yaml"
SUMMARY_FILE = "summary.json"
LEARNING_CURVE_FILE = "learning_curve.png"
ROLLOUT_FILE = "rollout.gif"  #: the final policy's episode, with logger.media on a dashboard backend


def conf_dir() -> Path:
    """The project's ``conf/`` folder (shared with :func:`fsc_torchrl.envs.registry.conf_dir`)."""
    from ..envs.registry import conf_dir as env_conf_dir

    return env_conf_dir()


def compose_config(overrides: Sequence[str] = (), config_name: str = "train") -> DictConfig:
    """Compose and finalize ``conf/<config_name>.yaml`` with command-line style ``overrides``,
    exactly as the recipe would see it (for tests and notebooks)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig

    if GlobalHydra.instance().is_initialized():
        # called from a recipe (@hydra.main, on this conf/): compose with its loader, then give
        # the recipe its own HydraConfig back
        previous = HydraConfig.instance().cfg
        try:
            cfg = compose(config_name, overrides=list(overrides), return_hydra_config=True)
            HydraConfig.instance().set_config(cfg)
            return finalize_config(cfg)
        finally:
            HydraConfig.instance().cfg = previous
    with initialize_config_dir(str(conf_dir()), version_base=None):
        cfg = compose(config_name, overrides=list(overrides), return_hydra_config=True)
        # the ${hydra:...} resolver reads the global HydraConfig, which compose() does not set
        HydraConfig.instance().set_config(cfg)
        return finalize_config(cfg)


def finalize_config(cfg: DictConfig) -> DictConfig:
    """Resolve every interpolation once, record the group choices, drop the ``hydra`` node."""
    from hydra.core.hydra_config import HydraConfig

    choices = dict(HydraConfig.get().runtime.choices)
    cfg = cfg.copy()
    with open_dict(cfg):
        cfg.pop("hydra", None)  # compose(return_hydra_config=True) adds it; its sweep keys do not resolve
    container = OmegaConf.to_container(cfg, resolve=True)
    container["choices"] = {group: choices.get(group) for group in GROUPS}
    _resolve_auto_choices(container)
    return OmegaConf.create(container)


def _resolve_auto_choices(container: dict) -> None:
    """The ``auto`` defaults, recorded in ``choices`` as what they became: ``features=auto`` is
    ``pooled`` on a fluid task (keeping its options) and ``none`` on an env without a fluid field;
    ``exploration=auto`` is ``pink`` for a deterministic actor and ``policy`` for sac and ppo."""
    from .environment import GYM_TASK

    resolved = {
        "features": ({"kind": "none"} if container["env"].get("task") == GYM_TASK else "pooled"),
        "exploration": ("pink" if container["algo"].get("family") == DETERMINISTIC else {"kind": POLICY_SAMPLING}),
    }
    for group, choice in resolved.items():
        if container[group].get("kind") != AUTO:
            continue
        if isinstance(choice, dict):
            container[group] = choice
        else:
            container[group]["kind"] = choice
        container["choices"][group] = container[group]["kind"]


def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _positive_number(value, name: str, upper: Optional[float] = None) -> float:
    """``value`` as a float in (0, upper] (or (0, inf)); a ValueError naming ``name`` otherwise."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and 0 < value < float("inf")
    if not ok or (upper is not None and value > upper):
        bound = f"in (0, {upper:g}]" if upper is not None else "a positive finite number"
        raise ValueError(f"{name} must be {bound}, got {value!r}")
    return float(value)


def validate_config(cfg: DictConfig) -> None:
    """Raise a ValueError naming the bad value of an inconsistent train config."""
    if cfg.algo.name not in ALGOS:
        raise ValueError(f"unknown algo {cfg.algo.name!r}; valid: {list(ALGOS)}")
    exploration = cfg.exploration.kind
    if cfg.algo.family == DETERMINISTIC and exploration not in EXPLORATIONS:
        raise ValueError(f"unknown exploration {exploration!r} for algo={cfg.algo.name}; valid: {list(EXPLORATIONS)}")
    if cfg.algo.family != DETERMINISTIC and exploration != POLICY_SAMPLING:
        raise ValueError(f"exploration={exploration}: algo={cfg.algo.name} explores by sampling its stochastic "
                         f"policy and would ignore it; leave exploration at its default (auto)")
    if cfg.logger.backend not in LOGGER_BACKENDS:
        raise ValueError(f"unknown logger {cfg.logger.backend!r}; valid: {list(LOGGER_BACKENDS)}")
    col = cfg.collector
    num_envs = _positive_int(col.num_envs, "collector.num_envs")
    fpb = _positive_int(col.frames_per_batch, "collector.frames_per_batch")
    total = _positive_int(col.total_frames, "collector.total_frames")
    if fpb % num_envs:
        raise ValueError(f"collector.frames_per_batch={fpb} is not a multiple of collector.num_envs={num_envs}")
    if total % fpb:
        raise ValueError(f"collector.total_frames={total} is not a multiple of collector.frames_per_batch={fpb}")
    from .ray_collection import RAY, backend, check_ray_config

    if backend(col) == RAY:
        check_ray_config(col, on_policy=cfg.algo.family == ON_POLICY, algo=cfg.algo.name)
    random_frames = col.init_random_frames
    if isinstance(random_frames, bool) or not isinstance(random_frames, int) or random_frames < 0 or random_frames % fpb:
        raise ValueError(f"collector.init_random_frames={col.init_random_frames} must be a non-negative "
                         f"multiple of collector.frames_per_batch={fpb}")
    from .warmup import behaviour_cloning, check_init_policy

    behaviour_cloning(cfg, check_init_policy(cfg, on_policy=cfg.algo.family == ON_POLICY))
    from .environment import residual_config

    residual_config(cfg)
    optim = cfg.optim
    for name in ("utd_ratio", "lr_actor", "lr_critic", "reward_scale"):
        if name in optim:
            _positive_number(optim[name], f"optim.{name}")
    if "lr_alpha" in cfg.algo:
        _positive_number(cfg.algo.lr_alpha, "algo.lr_alpha")
    for name in ("gamma", "tau"):
        _positive_number(optim[name], f"optim.{name}", upper=1.0)
    if optim.get("max_grad_norm") is not None:
        _positive_number(optim.max_grad_norm, "optim.max_grad_norm")
    _positive_int(optim.batch_size, "optim.batch_size")
    if cfg.algo.family == DETERMINISTIC:
        _positive_number(cfg.exploration.sigma, "exploration.sigma")
    for option in ("critic_layer_norm", "obs_norm"):
        if not isinstance(cfg.network.get(option, False), bool):
            raise ValueError(f"network.{option} must be true or false, got {cfg.network.get(option)!r}")
    _positive_int(cfg.replay.size, "replay.size")
    if cfg.replay.storage not in ("memory", "disk"):
        raise ValueError(f"unknown replay.storage {cfg.replay.storage!r}; valid: ['memory', 'disk']")
    _positive_int(cfg.eval.episodes, "eval.episodes")
    _positive_int(cfg.eval.num_envs, "eval.num_envs")
    _positive_int(cfg.eval.every_frames, "eval.every_frames")
    _positive_int(cfg.checkpoint.every_frames, "checkpoint.every_frames")
    _positive_int(cfg.checkpoint.keep, "checkpoint.keep")
    if cfg.fedg.enabled and not isinstance(cfg.fedg.get("batch_per_buffer", False), bool):
        raise ValueError(f"fedg.batch_per_buffer must be true or false, got {cfg.fedg.batch_per_buffer!r}")
    baseline = cfg.fedg.get("baseline", None)
    if baseline not in REWARD_BASELINES:
        raise ValueError(f"unknown fedg.baseline {baseline!r}; valid: {list(REWARD_BASELINES)}")
    if baseline is not None and cfg.fedg.enabled:
        raise ValueError(f"fedg.baseline={baseline} is a replacement for FEDG's guide: it needs fedg.enabled=false")
    if baseline == "curriculum" and not 0.0 <= float(cfg.fedg.switch_fraction) <= 1.0:
        raise ValueError(f"fedg.switch_fraction must be in [0, 1], got {cfg.fedg.switch_fraction!r}")
    if baseline == "reward_merge" and not math.isfinite(float(cfg.fedg.subgoal_weight)):
        raise ValueError(f"fedg.subgoal_weight must be finite, got {cfg.fedg.subgoal_weight!r}")
    if cfg.fedg.enabled and cfg.algo.family != DETERMINISTIC:
        raise ValueError(f"fedg=on needs a deterministic-actor algo (td3, sd3, two_step_sd3, n_step_sd3, 2sd3); "
                         f"got algo={cfg.algo.name!r}")
    _positive_int(cfg.torch_threads, "torch_threads")
    if cfg.threads is not None:
        _positive_int(cfg.threads, "threads")
    from .collection import resolve_mode, simulator_threads

    mode = resolve_mode(col, on_policy=cfg.algo.family == ON_POLICY, torch_threads=int(cfg.torch_threads))
    simulator_threads(cfg.threads, mode=mode, torch_threads=int(cfg.torch_threads))


# -- resume ---------------------------------------------------------------------------------------
def resume_config(cfg: DictConfig, overrides: Iterable[str] = ()) -> DictConfig:
    """The config of the run to continue: its stored ``config.yaml`` with the value overrides of
    this command applied (e.g. ``collector.total_frames=...`` to train longer).

    Group choices (``algo=...``) must match the stored ones; ``resume`` must name a run dir that
    holds a config and at least one checkpoint.
    """
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from .checkpoint import CheckpointError, list_checkpoints

    run_dir = Path(cfg.resume)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"resume={str(run_dir)!r}: no such run directory")
    stored_file = run_dir / CONFIG_FILE
    if not stored_file.is_file():
        raise FileNotFoundError(f"resume={str(run_dir)!r}: no {CONFIG_FILE} there (not a train run directory)")
    if not list_checkpoints(run_dir):
        raise CheckpointError(f"resume={str(run_dir)!r}: the run has no checkpoint under {run_dir / 'checkpoints'}")
    stored = OmegaConf.load(stored_file)
    for override in OverridesParser.create().parse_overrides(list(overrides)):
        key = override.key_or_group
        if key == "resume" or key.startswith("hydra"):
            continue
        value = override.value()
        if key in GROUPS:
            trained_with = stored.choices.get(key) or OLDER_RUNS_CHOICES.get(key)
            if value != trained_with:
                raise ValueError(f"resume: the run was trained with {key}={trained_with}; "
                                 f"it cannot continue with {key}={value}")
            continue
        if OmegaConf.select(stored, key, default="__missing__") == "__missing__":
            raise ValueError(f"resume: unknown config key {key!r}")
        OmegaConf.update(stored, key, value, merge=False)
    stored.resume = str(run_dir)
    stored.run_dir = str(run_dir)
    return stored


def group_choice(cfg: DictConfig, group: str) -> Optional[str]:
    """The option of config group ``group`` a finalized config was composed with."""
    return cfg.get("choices", {}).get(group)
