"""Who acts during an off-policy run's warm-up (``collector.init_policy``).

``random`` (the default): uniform random actions for the first ``collector.init_random_frames``
frames, drawn by TorchRL's collectors (``init_random_frames``). ``heuristic``: the task's scripted
controller (:mod:`fsc_torchrl.envs.heuristics`) acts instead, with Gaussian noise of std
``collector.init_noise`` (action units, clipped to the action box) so that its episodes differ,
in a batched env in the learner's process, before the run's own collector starts. Its frames
are stored, counted and logged like any other batch; updates start after them, as after random
frames.

Why: on tasks where random actions almost never reach the reward (scoop_target_balls: a good ball
in a lifted spoon), the critic of an off-policy run has nothing to learn from, and the actor
settles on doing nothing. Seeding the replay with the scripted controller's episodes is the
standard remedy (demonstrations in the replay, as in DDPGfD); the run then learns off-policy as
usual, and its controller owes the heuristic only its first replay rows.

With ``algo.bc_weight > 0`` the warm-up's rows are flagged as demonstrations, and the actor also
imitates them (by default only where its critic rates them above its own actions,
:mod:`fsc_torchrl.objectives.behaviour_cloning`): without it, the actor left the scripted
behaviour as soon as updates started (scoop_target_balls, docs/results/scoop_target_balls_warmup/,
where cloning did not keep it either).
"""

from __future__ import annotations

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase

INIT_POLICIES = ("random", "heuristic")


class NoisyHeuristic:
    """``heuristic``'s action plus ``N(0, std^2)`` per component, clipped to ``action_spec``'s box:
    a TorchRL-style policy (called on a TensorDict, writes ``"action"``)."""

    def __init__(self, heuristic, action_spec, std: float, seed: int):
        if not std >= 0.0:
            raise ValueError(f"collector.init_noise={std!r} must be a number >= 0")
        self.heuristic, self.std = heuristic, float(std)
        self.low, self.high = action_spec.space.low, action_spec.space.high
        self.generator = torch.Generator().manual_seed(int(seed))

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        action = self.heuristic(td).get("action")
        if self.std > 0.0:
            noise = torch.randn(action.shape, generator=self.generator) * self.std
            action = torch.maximum(torch.minimum(action + noise.to(action.dtype), self.high), self.low)
        return td.set("action", action)


def check_init_policy(cfg: DictConfig, on_policy: bool) -> str:
    """``cfg.collector.init_policy`` (default ``random``); a ValueError naming a bad value or a
    combination that cannot hold."""
    col = cfg.collector
    policy = col.get("init_policy", "random")
    if policy not in INIT_POLICIES:
        raise ValueError(f"unknown collector.init_policy={policy!r}; valid: {list(INIT_POLICIES)}")
    if policy == "heuristic":
        if on_policy:
            raise ValueError(f"collector.init_policy=heuristic: algo={cfg.algo.name} is on-policy and has no "
                             f"warm-up to fill (it learns from its own batches only)")
        if not int(col.init_random_frames):
            raise ValueError("collector.init_policy=heuristic needs collector.init_random_frames > 0 "
                             "(the frames the heuristic acts for)")
        noise = col.get("init_noise", 0.0)
        if isinstance(noise, bool) or not isinstance(noise, (int, float)) or not noise >= 0.0:
            raise ValueError(f"collector.init_noise={noise!r} must be a number >= 0")
    return policy


def behaviour_cloning(cfg: DictConfig, init_policy: str) -> bool:
    """Whether the run clones its warm-up's demonstrations (``algo.bc_weight > 0``: the trainer
    flags the warm-up's rows, :mod:`fsc_torchrl.objectives.behaviour_cloning`); a ValueError
    naming a bad weight or a run without demonstrations or without a deterministic actor."""
    from ..objectives.behaviour_cloning import check_weight
    from .config import DETERMINISTIC

    weight = cfg.algo.get("bc_weight", 0.0)
    try:
        weight = check_weight(weight)
    except ValueError as err:
        raise ValueError(f"algo.{err}") from None
    if weight == 0:
        return False
    if cfg.algo.family != DETERMINISTIC:
        raise ValueError(f"algo.bc_weight={weight}: behaviour cloning is a term of the deterministic actors' loss "
                         f"(td3 and the sd3 family), not of algo={cfg.algo.name}")
    if init_policy != "heuristic":
        raise ValueError(f"algo.bc_weight={weight} needs demonstrations: collector.init_policy=heuristic "
                         f"(got {init_policy!r})")
    return True


def scripted_controller(env, env_name: str):
    """The task's heuristic for ``env`` (a batched training env); a ValueError naming the env when
    it has none (gym envs, tasks without one)."""
    from ..envs.heuristics import make_heuristic
    from .environment import fluid_env

    base = fluid_env(env)
    if base is None:
        raise ValueError(f"collector.init_policy=heuristic: env {env_name!r} has no scripted controller")
    return make_heuristic(base)


def heuristic_warmup_collector(cfg: DictConfig, *, frames: int, frames_per_batch: int, seed: int):
    """A TorchRL ``Collector`` of ``frames`` frames (batches of ``frames_per_batch``) over a new
    batched env of ``collector.num_envs`` envs acting with the task's noisy heuristic; it owns
    the env (``shutdown(close_env=True)`` closes it)."""
    from .collection import make_collector
    from .environment import make_env

    col = cfg.collector
    env = make_env(cfg, num_envs=int(col.num_envs), seed=int(seed), device=cfg.device, timed=True)
    try:
        heuristic = scripted_controller(env, cfg.env_name)
    except ValueError:
        env.close()
        raise
    policy = NoisyHeuristic(heuristic, env.action_spec, float(col.get("init_noise", 0.0)), seed)
    return make_collector(mode="sync", env=env, env_factory=None, policy=policy, frames_per_batch=int(frames_per_batch),
                          total_frames=int(frames), random_frames=0)
