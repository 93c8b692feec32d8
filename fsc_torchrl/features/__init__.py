"""Fluid velocity features u of the state s = (d q u): autoencoders, baselines, TorchRL transforms.

>>> from fsc_torchrl.features import load_encoder, make_features
>>> ae = load_encoder("scoop", quality="small")        # trained autoencoder of the scoop tasks
>>> z = ae.encode(field)                                # [B, 2, 64, 64] (m/s) -> [B, 128]
>>> env = TransformedEnv(make_env("scoop_balls"), make_features("encoder", "scoop_balls", "small", scale=0.1))

Modules: :mod:`.autoencoder` (the network), :mod:`.checkpoint` (state_dict + JSON config files),
:mod:`.pretrained` (:func:`load_encoder`), :mod:`.geometry` (field shape and boundary mask of an
env), :mod:`.transform` (:class:`FluidFeatures`), :mod:`.pooled` (the no-training baseline),
:mod:`.factory` (:func:`make_features`), and for producing encoders :mod:`.dataset`,
:mod:`.collection` and :mod:`.training` (driven by recipes/collect_fields.py and
recipes/pretrain_encoder.py).
"""

from .autoencoder import DEFAULT_LATENT_DIM, PAPER_FIELD_SHAPES, AutoencoderConfig, FieldAutoencoder, make_autoencoder
from .checkpoint import CheckpointError, load_autoencoder, read_metadata, save_autoencoder
from .factory import FEATURE_KINDS, make_features
from .geometry import boundary_mask, env_field_geometry
from .pooled import PooledVelocity, pool_field
from .pretrained import cache_dir, families, load_encoder, qualities
from .transform import FieldFeatureTransform, FluidFeatures

__all__ = [
    "AutoencoderConfig", "CheckpointError", "DEFAULT_LATENT_DIM", "FEATURE_KINDS", "FieldAutoencoder",
    "FieldFeatureTransform", "FluidFeatures", "PAPER_FIELD_SHAPES", "PooledVelocity", "boundary_mask", "cache_dir",
    "env_field_geometry", "families", "load_autoencoder", "load_encoder", "make_autoencoder", "make_features",
    "pool_field", "qualities", "read_metadata", "save_autoencoder",
]
