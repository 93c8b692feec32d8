"""The env a run trains and evaluates on: a batched benchmark env (or gym's Pendulum for a sanity
check) with the transforms the training code relies on, and its specs without a simulator.

Transforms (TorchRL's own):

* ``StepTimer`` (training envs): ``sim_seconds``, the simulator's share of the run's time;
* ``InitTracker``: ``is_init`` restarts the per-episode noise (pink, OU);
* ``RewardSum`` / ``StepCounter``: ``episode_reward`` and ``step_count`` for the training logs;
* the fluid-feature transform of the ``features`` group (``fsc_torchrl.features.make_features``);
* ``ExcludeTransform("fluid_velocity")``: the raw field (``[2, 64, 64]`` per state, 100x the
  state vector) never reaches the collector's batches or the replay buffer;
* ours, with ``residual.base=heuristic``: :class:`~fsc_torchrl.envs.residual.ResidualAction`,
  the policy's action corrects the task's scripted controller (residual control).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Optional

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.data import TensorSpec
from torchrl.envs import Compose, EnvBase, ExcludeTransform, InitTracker, RewardSum, StepCounter, TransformedEnv

from .. import keys

#: ``task`` of an env config that is a gymnasium env, not a fluid benchmark (conf/env/pendulum.yaml)
GYM_TASK = "gym"


def is_gym_env(env_cfg: DictConfig) -> bool:
    return env_cfg.get("task") == GYM_TASK


def env_options(env_cfg: DictConfig, **overrides) -> dict:
    """The options of an env config for :func:`fsc_torchrl.envs.make_env` (without ``task``)."""
    options = {k: v for k, v in OmegaConf.to_container(env_cfg, resolve=True).items() if k != "task"}
    options.update(overrides)
    return options


def episode_length(env_cfg: DictConfig) -> int:
    """Steps of a full episode (the time limit)."""
    return int(env_cfg.max_steps)


def make_base_env(env_name: str, env_cfg: DictConfig, num_envs: int, seed: int, device="cpu",
                  **overrides) -> EnvBase:
    """The untransformed env: ``fsc_torchrl.envs.make_env`` or, for a gym task, a ``SerialEnv``
    of TorchRL ``GymEnv`` s (batch ``[num_envs]`` like the benchmark envs)."""
    if is_gym_env(env_cfg):
        from torchrl.envs import GymEnv, SerialEnv

        if overrides:
            raise ValueError(f"env {env_name!r} (gym {env_cfg.gym_id}) has no option(s) {sorted(overrides)}")
        # SerialEnv even for one env: every env of a run then has a leading env axis
        env = SerialEnv(num_envs, partial(GymEnv, env_cfg.gym_id, device=device,
                                          max_episode_steps=episode_length(env_cfg)))
        env.set_seed(seed)
        if env_cfg.get("subgoal") is not None:  # a sanity task with a sub-goal region (FEDG)
            from ..envs.gym_subgoals import make_gym_subgoal

            env = TransformedEnv(env, make_gym_subgoal(OmegaConf.to_container(env_cfg.subgoal, resolve=True)))
        return env
    from ..envs import make_env

    return make_env(env_name, num_envs=num_envs, device=device, seed=seed, **env_options(env_cfg, **overrides))


def residual_config(cfg: DictConfig) -> Optional[float]:
    """The residual scale of run config ``cfg`` (``residual.base=heuristic``), None without one
    (``residual.base=none``, or a config saved before the option existed); a ValueError naming a
    bad value or a combination that cannot hold."""
    from ..envs.residual import RESIDUAL_BASES, check_residual_scale

    residual = cfg.get("residual", None) or {}
    base = residual.get("base", "none")
    if base not in RESIDUAL_BASES:
        raise ValueError(f"unknown residual.base={base!r}; valid: {list(RESIDUAL_BASES)}")
    if base == "none":
        return None
    if is_gym_env(cfg.env):
        raise ValueError(f"residual.base=heuristic: env {cfg.env_name!r} (gym {cfg.env.gym_id}) has no scripted controller")
    scale = check_residual_scale(residual.get("scale", None))
    if cfg.get("collector", {}).get("init_policy", "random") == "heuristic":
        raise ValueError("collector.init_policy=heuristic with residual.base=heuristic: the warm-up would add the "
                         "heuristic's action to itself; warm up with init_policy=random (a random residual)")
    return scale


def make_feature_transform(features_cfg: DictConfig, env_name: str, quality: Optional[str]):
    """The fluid-feature transform of the ``features`` group (None for ``none``)."""
    kind = features_cfg.kind
    if kind == "none":
        return None
    try:
        from ..features import make_features
    except ImportError as err:  # the features package is optional for features=none
        raise ImportError(f"features={kind} needs fsc_torchrl.features ({err}); use features=none") from err
    options = {k: v for k, v in OmegaConf.to_container(features_cfg, resolve=True).items() if k != "kind"}
    if not options.get("concat", True):
        raise ValueError("features.concat=false: the networks read only `observation`, so the features "
                         "must be appended to it (features.concat=true)")
    return make_features(kind, env_name, quality, **options)


def _training_transforms(feature_transform, drop_field: bool, timed: bool, residual=None) -> Compose:
    transforms = [InitTracker(), RewardSum(), StepCounter()]
    if residual is not None:  # inverses run last to first: the heuristic acts before the timer starts (sim_seconds)
        transforms.insert(0, residual)
    if timed:  # first: it times the base env's step alone
        from .collection import StepTimer

        transforms.insert(0, StepTimer())
    if feature_transform is not None:
        transforms.append(feature_transform)
    if drop_field:
        transforms.append(ExcludeTransform(keys.FLUID_VELOCITY))
    return Compose(*transforms)


def make_env(cfg: DictConfig, *, num_envs: int, seed: int, device="cpu", quality: Optional[str] = None,
             timed: bool = False) -> TransformedEnv:
    """The env of run config ``cfg`` with the training transforms.

    ``timed``: also write each step's simulator time (:class:`~.collection.StepTimer`, the
    training env's ``sim_seconds``).

    With ``residual.base=heuristic`` the env acts with the task's heuristic plus ``residual.scale`` x
    the policy's action (:class:`~fsc_torchrl.envs.residual.ResidualAction`).

    ``quality`` evaluates at the other env quality than the run's (64² <-> 128²): the features are
    still those of the training quality, so this works only for features that do not depend on
    the field's resolution (``none``, ``pooled``); others raise a ValueError saying so.
    """
    env_cfg, env_name = cfg.env, cfg.env_name
    if is_gym_env(env_cfg):
        if cfg.features.kind != "none":
            raise ValueError(f"features={cfg.features.kind} needs the fluid_velocity field; env {env_name!r} "
                             f"(gym {env_cfg.gym_id}) has none: use features=none")
        if quality is not None:
            raise ValueError(f"env {env_name!r} has no quality option (got quality={quality!r})")
    overrides = {} if quality is None else {"quality": quality}
    base = make_base_env(env_name, env_cfg, num_envs, seed, device, **overrides)
    train_quality = None if is_gym_env(env_cfg) else env_cfg.quality
    features = make_feature_transform(cfg.features, env_name, train_quality)
    # drop_field: the feature transform already removes the field
    drop = keys.FLUID_VELOCITY in base.observation_spec.keys() and not cfg.features.get("drop_field", False)
    scale = residual_config(cfg)
    residual = None
    if scale is not None:
        from ..envs.residual import ResidualAction

        residual = ResidualAction(base, scale)
    env = TransformedEnv(base, _training_transforms(features, drop, timed, residual))
    try:
        env.observation_spec  # the feature transform checks the field's shape here
    except ValueError as err:
        if quality is not None and quality != train_quality:
            raise ValueError(f"features={cfg.features.kind} was built for env quality {train_quality!r} and cannot read "
                             f"the fields of env.quality={quality!r} ({err}); evaluating at another quality needs "
                             f"resolution-independent features (features=none or pooled)") from err
        raise
    return env


def fluid_env(env: EnvBase):
    """The :class:`~fsc_torchrl.envs.FluidSolidEnv` under ``env``'s transforms (None for gym envs)."""
    from ..envs import FluidSolidEnv

    base = env.base_env if isinstance(env, TransformedEnv) else env
    return base if isinstance(base, FluidSolidEnv) else None


# -- specs ----------------------------------------------------------------------------------------
@dataclass
class EnvSpecs:
    """What the networks and modules of a run need to know about its env."""

    observation_dim: int
    action_spec: TensorSpec  #: unbatched Bounded action spec
    episode_length: int
    metric_keys: tuple
    has_subgoal_reward: bool  #: the env has a sub-goal region Omega (its subgoal_reward is not always 0)
    #: the task's Omega is |subgoal_reward| > subgoal_atol (0 but for music's dense guide reward)
    subgoal_atol: float = 0.0

    def fedg_subgoal_atol(self, fedg_cfg) -> float:
        """The threshold FEDG uses: ``fedg.subgoal_atol`` where set, else the task's."""
        atol = fedg_cfg.get("subgoal_atol", None)
        return self.subgoal_atol if atol is None else float(atol)

    @classmethod
    def from_env(cls, env: EnvBase, episode_len: int) -> "EnvSpecs":
        obs_spec = env.observation_spec
        task = getattr(fluid_env(env), "task", None)
        # a fluid env always writes subgoal_reward (0 without a sub-goal): its task says whether it has one
        subgoal = task.defines_subgoal if task is not None else keys.SUBGOAL_REWARD in obs_spec.keys()
        return cls.from_specs(obs_spec, env.action_spec_unbatched, episode_len, subgoal,
                              float(getattr(task, "subgoal_atol", 0.0)))

    @classmethod
    def from_specs(cls, obs_spec, action_spec: TensorSpec, episode_len: int, has_subgoal_reward: bool,
                   subgoal_atol: float = 0.0) -> "EnvSpecs":
        metric_keys = tuple(obs_spec[keys.METRICS].keys()) if keys.METRICS in obs_spec.keys() else ()
        return cls(
            observation_dim=int(obs_spec[keys.OBSERVATION].shape[-1]),
            action_spec=action_spec,
            episode_length=int(episode_len),
            metric_keys=metric_keys,
            has_subgoal_reward=bool(has_subgoal_reward),
            subgoal_atol=float(subgoal_atol),
        )


def specs_from_config(cfg: DictConfig) -> EnvSpecs:
    """:class:`EnvSpecs` of a run config without building its simulator (no Taichi fields):
    from the task definition and the feature transform's spec."""
    env_cfg = cfg.env
    if is_gym_env(env_cfg):
        env = make_env(cfg, num_envs=1, seed=0)
        specs = EnvSpecs.from_env(env, episode_length(env_cfg))
        env.close()
        return specs
    import numpy as np

    from ..envs import make_task, task_specs

    task = make_task(cfg.env_name, **env_options(env_cfg))
    layout, _ = task.build_scene(np.random.default_rng(0))
    specs = task_specs(task, layout)  # the env's own specs, unbatched
    obs = specs["observation"]
    features = make_feature_transform(cfg.features, cfg.env_name, env_cfg.quality)
    if features is not None:
        obs = features.transform_observation_spec(obs)
    return EnvSpecs.from_specs(obs, specs["action"], task.max_steps, task.defines_subgoal, task.subgoal_atol)
