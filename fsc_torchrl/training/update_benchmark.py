"""Time one :meth:`Algorithm.update` of a preset against the same math in plain PyTorch
(``recipes/benchmark.py update=<algo> experiment=<preset>``).

No simulator runs: the algorithm is built by :func:`~fsc_torchrl.training.make_algorithm` from the
preset's specs (:func:`~fsc_torchrl.training.specs_from_config`), and the replay rows are random
rows of the preset's shapes, made by :class:`~fsc_torchrl.data.NStepTransitionBuilder` from a
random collector batch (terminations, truncations and invalid levels included) with the algo's
``num_steps`` levels.

PPO has no replay: its update is one minibatch gradient step of
:meth:`~fsc_torchrl.training.algorithms.ProximalPolicyOptimization.update_on_policy` (loss forward,
backward, gradient clipping, Adam step on ``algo.minibatch_size`` rows;
:meth:`ProximalPolicyOptimization.update`). Its rows (:func:`on_policy_rows`) are a random
collector batch of the preset's shapes on which the algorithm's own policy drew the actions and
wrote ``loc``, ``scale`` and the log-probability, as the collector does, and GAE wrote the
advantages and value targets, as ``update_on_policy`` does once per epoch; the minibatches are
consecutive slices of a random permutation of the rows (sampling without replacement). GAE
itself is not timed (it runs once per epoch, not per minibatch).

Our update and the plain reference
(:mod:`~fsc_torchrl.training.reference_updates`) are timed alternately in the same process (A B A
B ...), each on the same sampled batch, so that a shared machine's load affects both alike.
"""

from __future__ import annotations

import statistics
import time
from typing import Dict, Sequence

import torch
from omegaconf import DictConfig
from tensordict import TensorDict, TensorDictBase

from ..data import NStepTransitionBuilder
from .algorithms import make_algorithm
from .allocator import keep_freed_memory_for_reuse
from .config import ALGOS, compose_config, conf_dir
from .environment import specs_from_config
from .reference_updates import make_reference_update

#: algos whose update the benchmark times (PPO: one minibatch step, see the module docstring)
UPDATE_ALGOS = tuple(ALGOS)
#: rows in the random replay pool (sampled batches are drawn from it)
POOL_ROWS = 4096
#: the random collector batch: envs, termination probability per step, truncation period
POOL_ENVS, TERMINATION_PROB, TRUNCATION_PERIOD = 8, 0.02, 50
#: untimed updates of each side before timing
WARMUP_UPDATES = 5


def preset_names() -> list[str]:
    """The ``experiment=`` presets of conf/experiment/ (``cpu/scoop_balls``, ...)."""
    root = conf_dir() / "experiment"
    return sorted(str(p.relative_to(root).with_suffix("")) for p in root.rglob("*.yaml") if not p.name.startswith("_"))


def check_arguments(algo: str, preset: str, updates) -> int:
    """Raise a ValueError naming the bad value; returns ``updates`` as an int."""
    if algo not in UPDATE_ALGOS:
        raise ValueError(f"unknown update={algo!r}; valid: {list(UPDATE_ALGOS)}")
    presets = preset_names()
    if preset not in presets:
        raise ValueError(f"unknown experiment={preset!r}; valid: {presets}")
    try:
        count = int(str(updates))
    except ValueError:
        count = None
    if count is None or count < 1:
        raise ValueError(f"updates must be a positive integer, got updates={updates!r}")
    return count


def _random_episode_ends(g: torch.Generator, num_rows: int):
    """``(shape, terminated, truncated)`` of a random ``[POOL_ENVS, T]`` collector batch holding at
    least ``num_rows`` steps: random terminations, periodic truncations."""
    steps = -(-num_rows // POOL_ENVS)
    shape = (POOL_ENVS, steps)
    terminated = torch.rand(*shape, 1, generator=g) < TERMINATION_PROB
    truncated = ((torch.arange(steps) + 1) % TRUNCATION_PERIOD == 0).expand(*shape).unsqueeze(-1) & ~terminated
    return shape, terminated, truncated


def random_rows(cfg: DictConfig, observation_dim: int, action_spec, num_steps: int, *, seed: int = 0,
                num_rows: int = POOL_ROWS, following_root_keys: Sequence = ("action",)) -> TensorDictBase:
    """``[N]`` replay rows of random data, as :class:`NStepTransitionBuilder` builds them from a
    ``[POOL_ENVS, T]`` collector batch with random terminations and periodic truncations; every
    following root key but the action (sac_retrace's behaviour log-probability) gets random
    negative values."""
    g = torch.Generator().manual_seed(seed)
    low, high = action_spec.space.low, action_spec.space.high
    shape, terminated, truncated = _random_episode_ends(g, num_rows)
    steps = shape[1]
    done = terminated | truncated
    episode = torch.cat([torch.zeros(POOL_ENVS, 1, dtype=torch.long), done[:, :-1, 0].long().cumsum(1)], 1)
    traj_ids = episode + POOL_ENVS * torch.arange(POOL_ENVS).unsqueeze(1) * steps
    batch = TensorDict({
        "observation": torch.randn(*shape, observation_dim, generator=g),
        "action": low + (high - low) * torch.rand(*shape, *low.shape, generator=g),
        "collector": {"traj_ids": traj_ids},
        "next": {"observation": torch.randn(*shape, observation_dim, generator=g),
                 "reward": torch.randn(*shape, 1, generator=g),
                 "done": done, "terminated": terminated, "truncated": truncated},
    }, list(shape))
    for key in following_root_keys:
        if key != "action":
            batch.set(key, -torch.rand(*shape, generator=g) * 3.0)
    builder = NStepTransitionBuilder(max(num_steps, 1), following_root_keys=tuple(following_root_keys))
    rows = [builder(batch)]
    tail = builder.flush()
    if tail is not None:
        rows.append(tail)
    return torch.cat(rows)[:num_rows]


def on_policy_rows(algorithm, observation_dim: int, *, seed: int = 0, num_rows: int = POOL_ROWS) -> TensorDictBase:
    """``[N]`` rows of a random ``[POOL_ENVS, T]`` collector batch for PPO: random observations,
    rewards, terminations and periodic truncations; actions, ``loc``, ``scale`` and the
    log-probability drawn by ``algorithm.policy`` (exploration RANDOM, as the collector);
    ``advantage``, ``value_target`` and ``state_value`` written by ``algorithm.advantage``
    (GAE), flattened in collector order."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    g = torch.Generator().manual_seed(seed)
    shape, terminated, truncated = _random_episode_ends(g, num_rows)
    observations = torch.randn(POOL_ENVS, shape[1] + 1, observation_dim, generator=g)
    batch = TensorDict({
        "observation": observations[:, :-1],
        "next": {"observation": observations[:, 1:], "reward": torch.randn(*shape, 1, generator=g),
                 "done": terminated | truncated, "terminated": terminated, "truncated": truncated},
    }, list(shape), names=[None, "time"])
    # the policy draws from torch's global generator: seeded here, and restored after, so that the
    # rows are a function of ``seed`` alone
    with torch.random.fork_rng(devices=[]), torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        torch.manual_seed(seed)
        algorithm.policy(batch)
        algorithm.advantage(batch)
    return batch.reshape(-1)[:num_rows]


def _minibatches(rows: TensorDictBase, size: int, count: int, generator: torch.Generator) -> list:
    """``count`` minibatches of ``size`` rows: consecutive slices of random permutations."""
    out = []
    while len(out) < count:
        order = torch.randperm(len(rows), generator=generator)
        out.extend(rows[order[i:i + size]] for i in range(0, len(rows) - size + 1, size))
    return out[:count]


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def benchmark_update(algo: str, preset: str, updates: int, *, seed: int = 0,
                     warmup: int = WARMUP_UPDATES, overrides: Sequence[str] = ()) -> Dict[str, object]:
    """Time ``updates`` updates of ``algo`` at preset ``preset`` and of its plain reference,
    interleaved; returns the keys ``recipes/benchmark.py update=...`` writes."""
    updates = check_arguments(algo, preset, updates)
    cfg = compose_config([f"experiment={preset}", f"algo={algo}", *overrides])
    torch.manual_seed(seed)
    specs = specs_from_config(cfg)
    algorithm = make_algorithm(cfg, specs)
    # after the specs: building a gym env (Pendulum) changes torch's thread count
    torch.set_num_threads(int(cfg.torch_threads))
    reference = make_reference_update(algorithm)
    g = torch.Generator().manual_seed(seed + 1)
    count = min(updates + warmup, 64)
    if algorithm.on_policy:
        rows = on_policy_rows(algorithm, specs.observation_dim, seed=seed)
        batch_size = algorithm.minibatch_size
        batches = _minibatches(rows, batch_size, count, g)
    else:
        rows = random_rows(cfg, specs.observation_dim, specs.action_spec, algorithm.num_steps, seed=seed)
        batch_size = int(cfg.optim.batch_size)
        batches = [rows[torch.randint(len(rows), (batch_size,), generator=g)] for _ in range(count)]
    plain_batches = [reference.batch_from_rows(b) for b in batches]
    ours, plain = [], []
    for i in range(warmup + updates):
        j = i % len(batches)
        t_ours = _timed(lambda: algorithm.update(batches[j]))
        t_plain = _timed(lambda: reference.update(plain_batches[j]))
        if i >= warmup:
            ours.append(t_ours)
            plain.append(t_plain)
    ms = 1000.0 * statistics.median(ours)
    plain_ms = 1000.0 * statistics.median(plain)
    return {
        "update": algo,
        "experiment": preset,
        "updates": updates,
        "ms_per_update": round(ms, 3),
        "updates_per_s": round(1000.0 / ms, 2),
        "plain_ms_per_update": round(plain_ms, 3),
        "ratio": round(ms / plain_ms, 3),
        "obs_dim": int(specs.observation_dim),
        "action_dim": int(specs.action_spec.shape[-1]),
        "hidden": [int(h) for h in cfg.network.hidden],
        "batch_size": batch_size,
        "target_samples": int(cfg.target_samples),
        "num_steps": int(algorithm.num_steps),
        "torch_threads": torch.get_num_threads(),
        "malloc_tuned": keep_freed_memory_for_reuse(),
    }


