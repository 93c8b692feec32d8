"""Seeds and random-number-generator states of a run, for reproducible starts and checkpoints.

Stored in a checkpoint: torch's, NumPy's and Python's global generators, the generators of the
exploration modules (``torch.Generator`` attributes) and the envs' own generators (the
benchmark envs' per-env NumPy generators; gym envs' ``np_random``). The simulator's state is not
stored: a resumed run starts every env with a fresh episode drawn from the restored generators.
"""

from __future__ import annotations

import logging
import random
from typing import Dict, List, Optional

import numpy as np
import torch

log = logging.getLogger(__name__)


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def global_rng_state() -> dict:
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}


def set_global_rng_state(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])


def module_generators(*modules) -> Dict[str, torch.Generator]:
    """``torch.Generator`` attributes of ``modules`` and their submodules, by qualified name."""
    found: Dict[str, torch.Generator] = {}
    for i, module in enumerate(m for m in modules if m is not None):
        for name, sub in module.named_modules():
            gen = getattr(sub, "generator", None)
            if isinstance(gen, torch.Generator):
                found[f"{i}.{name}"] = gen
    return found


def _env_generators(env) -> Optional[List[np.random.Generator]]:
    """The NumPy generators of a (transformed) benchmark env or SerialEnv of gym envs."""
    from .environment import fluid_env

    fluid = fluid_env(env)
    if fluid is not None:
        return list(fluid._rngs)  # one per sub-env (FluidSolidEnv draws initial states from them)
    base = getattr(env, "base_env", env)
    if getattr(base, "is_closed", False):
        return None
    workers = base.__dict__.get("_envs")  # SerialEnv's gym workers (not its attribute dispatch)
    if workers is None:
        return None
    gens = []
    for worker in workers:
        gym_env = getattr(worker, "_env", None)
        gen = getattr(getattr(gym_env, "unwrapped", None), "np_random", None)
        if not isinstance(gen, np.random.Generator):
            return None
        gens.append(gen)
    return gens


def env_rng_state(env) -> Optional[list]:
    gens = _env_generators(env)
    return None if gens is None else [g.bit_generator.state for g in gens]


def set_env_rng_state(env, state: Optional[list]) -> None:
    if state is None:
        return
    gens = _env_generators(env)
    if gens is None or len(gens) != len(state):
        log.warning("could not restore the env generators (%s stored); the env keeps its own seeds",
                    len(state))
        return
    for gen, s in zip(gens, state):
        gen.bit_generator.state = s
