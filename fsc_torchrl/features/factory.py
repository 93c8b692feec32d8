"""``make_features``: the fluid-feature transform of an experiment, by kind (config group conf/features/).

Kinds (the ablation of the paper's u in s = (d q u)):

``encoder``
    :class:`~fsc_torchrl.features.transform.FluidFeatures`: the pretrained autoencoder's latent.
``pooled``
    :class:`~fsc_torchrl.features.pooled.PooledVelocity`: the velocity averaged over a coarse
    grid, no training needed.
``none``
    no transform: the state is (d q) only.
"""

from typing import Optional, Sequence, Union

from torchrl.envs.transforms import Compose, ExcludeTransform, Transform

from .pooled import DEFAULT_POOL_CELLS, PooledVelocity
from .. import keys
from .transform import FluidFeatures

FEATURE_KINDS = ("encoder", "pooled", "none")
DEFAULT_QUALITY = "small"  #: without an env name: the envs' default quality


def make_features(kind: str, env_name: Optional[str] = None, quality: Optional[str] = None, *,
                  checkpoint: Optional[str] = None, scale: float = 1.0, concat: bool = True,
                  grid: Union[int, Sequence[int]] = DEFAULT_POOL_CELLS, drop_field: bool = False,
                  in_key=keys.FLUID_VELOCITY, out_key=keys.FLUID_FEATURES, observation_key=keys.OBSERVATION) -> Optional[Transform]:
    """The feature transform of ``kind`` (:data:`FEATURE_KINDS`) for env ``env_name`` at ``quality``.

    Parameters
    ----------
    quality:
        The env's quality; None: the one in its config (conf/env/<env_name>.yaml), else "small".
    checkpoint:
        ``encoder``: a checkpoint path; None: the pretrained encoder of ``env_name``'s task family.
    scale, concat:
        Factor on the features, and whether they are appended to ``observation``.
    grid:
        ``pooled``: blocks per axis (an int: every axis of the env's field).
    drop_field:
        Also remove ``fluid_velocity`` from the env's output (saves replay memory), with
        TorchRL's :class:`~torchrl.envs.transforms.ExcludeTransform`.

    Returns None for ``none``.
    """
    if kind not in FEATURE_KINDS:
        raise ValueError(f"unknown feature kind {kind!r}; valid: {list(FEATURE_KINDS)}")
    if kind == "none":
        return None
    if quality is None:
        from ..envs.registry import env_config

        quality = env_config(env_name)["quality"] if env_name is not None else DEFAULT_QUALITY
    keys = dict(in_key=in_key, out_key=out_key, observation_key=observation_key, scale=scale, concat=concat)
    if kind == "encoder":
        source = checkpoint if checkpoint is not None else env_name
        if source is None:
            raise ValueError("features 'encoder' needs env_name (its family's pretrained encoder) or a checkpoint")
        transform = FluidFeatures(source, quality=quality, **keys)
    else:
        spatial_dims = 2
        if isinstance(grid, int) and env_name is not None:
            from .geometry import env_field_geometry

            spatial_dims = len(env_field_geometry(env_name, quality)[0]) - 1
        transform = PooledVelocity(grid, spatial_dims=spatial_dims, **keys)
    return Compose(transform, ExcludeTransform(in_key)) if drop_field else transform
