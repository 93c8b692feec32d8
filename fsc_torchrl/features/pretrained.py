"""Where the trained autoencoder of each task family and env quality lives, and :func:`load_encoder`.

One encoder per task family (all envs of a family share the tank, so they share the fluid
feature) and env quality (the field's resolution). ``<family>_<quality>.pt`` is looked up in

1. ``fsc_torchrl/features/pretrained/`` -- small checkpoints shipped with the package;
2. ``$FSC_TORCHRL_CACHE/encoders/`` (default ``~/.cache/fsc_torchrl/encoders/``) -- encoders
   trained locally (``recipes/pretrain_encoder.py ... install=cache``).

Encoders are never trained implicitly on first use: collecting fields takes minutes to hours of
simulation, so a missing one is an error that gives the recipe commands producing it.
"""

import os
from pathlib import Path
from typing import Tuple, Union

from .autoencoder import FieldAutoencoder
from .checkpoint import load_autoencoder

PACKAGE_DIR = Path(__file__).resolve().parent / "pretrained"
CACHE_ENV_VAR = "FSC_TORCHRL_CACHE"
DEFAULT_CACHE = Path("~/.cache/fsc_torchrl")
CHECKPOINT_SUFFIX = ".pt"


def qualities() -> Tuple[str, ...]:
    """The env qualities (field resolutions) of any task family, as each family's task class
    names them (its ``QUALITIES``)."""
    from ..envs.registry import TASK_FAMILIES

    found = set()
    for _, task_cls in TASK_FAMILIES.values():
        found |= set(task_cls.QUALITIES)
    return tuple(sorted(found))


def families() -> Tuple[str, ...]:
    """The task families (:data:`fsc_torchrl.envs.registry.TASK_FAMILIES`)."""
    from ..envs.registry import TASK_FAMILIES

    return tuple(TASK_FAMILIES)


def family_envs(family: str) -> Tuple[str, ...]:
    """The registered envs of task ``family``."""
    from ..envs.registry import ENVS, env_config

    return tuple(name for name in ENVS if env_config(name)["task"] == family)


def family_of(name: str) -> str:
    """The task family of ``name``, a family or an env name; ValueError listing both otherwise."""
    from ..envs.registry import ENVS, env_config

    if name in families():
        return name
    if name in ENVS:
        return env_config(name)["task"]
    raise ValueError(f"unknown encoder {name!r}; valid: a task family {list(families())}, an env name "
                     f"{list(ENVS)}, or a checkpoint path (*{CHECKPOINT_SUFFIX})")


def cache_dir() -> Path:
    """Folder of locally trained encoders (``$FSC_TORCHRL_CACHE/encoders``)."""
    return Path(os.environ.get(CACHE_ENV_VAR, DEFAULT_CACHE)).expanduser() / "encoders"


def checkpoint_name(family: str, quality: str) -> str:
    return f"{family}_{quality}{CHECKPOINT_SUFFIX}"


def candidate_paths(family: str, quality: str) -> Tuple[Path, Path]:
    """Where the encoder of ``family`` at ``quality`` is looked for, in order."""
    name = checkpoint_name(family, quality)
    return PACKAGE_DIR / name, cache_dir() / name


def recipe_commands(family: str, quality: str) -> str:
    """The shell commands that produce (and install) the encoder of ``family`` at ``quality``."""
    envs = family_envs(family)
    collect = [f"python recipes/collect_fields.py env={e} env.quality={quality}" for e in envs]
    train = (f"python recipes/pretrain_encoder.py env={envs[0]} env.quality={quality} "
             f"data_envs=[{','.join(envs)}] install=cache")
    return "\n  ".join(collect + [train])


def _looks_like_path(name) -> bool:
    return isinstance(name, Path) or str(name).endswith(CHECKPOINT_SUFFIX) or os.sep in str(name)


def load_encoder(name_or_path: Union[str, Path], quality: str = "paper", device="cpu") -> FieldAutoencoder:
    """The trained autoencoder of a task family (or of an env name's family) at env ``quality``,
    or the one in a checkpoint file; in eval mode on ``device``.

    ``encode(field)`` maps ``[B, C, *grid]`` fields (m/s) to ``[B, latent]``; ``decode`` maps back.
    ``quality`` is ignored for a path. Raises ValueError for an unknown name or quality and
    FileNotFoundError, with the recipe commands that produce it, for a missing encoder.
    """
    if _looks_like_path(name_or_path):
        return load_autoencoder(name_or_path, map_location=device)
    family = family_of(str(name_or_path))
    if quality not in qualities():
        raise ValueError(f"unknown quality {quality!r}; valid: {list(qualities())}")
    for path in candidate_paths(family, quality):
        if path.is_file():
            return load_autoencoder(path, map_location=device)
    looked = ", ".join(str(p) for p in candidate_paths(family, quality))
    raise FileNotFoundError(
        f"no pretrained encoder for task family {family!r} at quality {quality!r} (looked in {looked}). "
        f"Produce it with:\n  {recipe_commands(family, quality)}")
