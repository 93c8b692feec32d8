"""Autoencoder checkpoints: a state_dict plus a JSON-able config and metadata, written atomically.

A checkpoint is one ``torch.save`` file holding plain data only::

    {"format": "fsc_torchrl.field_autoencoder", "version": 1,
     "config": AutoencoderConfig.to_dict(),        # rebuilds the architecture
     "metadata": {...},                            # JSON-able: data set, errors, settings
     "state_dict": {...}}                          # weights + buffers (mask, scale)

It is read with ``torch.load(weights_only=True)``, so no pickled module or class is ever
executed; the model is rebuilt from ``config``. Writes go to a temporary file in the target's
folder that is then renamed over it (``os.replace``), so a reader never sees half a file.
"""

import json
from pathlib import Path
from typing import Optional, Union

import torch

from .atomic import atomic_write
from .autoencoder import AutoencoderConfig, FieldAutoencoder

FORMAT = "fsc_torchrl.field_autoencoder"
VERSION = 1
RECREATE_HINT = "re-create it with recipes/pretrain_encoder.py (see fsc_torchrl.features.load_encoder)"


class CheckpointError(ValueError):
    """A file that is not a readable autoencoder checkpoint (corrupted, truncated, wrong format)."""


def _json_checked(name: str, value) -> dict:
    """``value`` as plain JSON types (a str subclass such as torch.__version__ would be pickled as its class)."""
    try:
        return json.loads(json.dumps(value))
    except (TypeError, ValueError) as e:
        raise ValueError(f"checkpoint {name} must be JSON-able (str, number, bool, None, list, dict): {e}") from None


def save_autoencoder(model: FieldAutoencoder, path: Union[str, Path], metadata: Optional[dict] = None) -> Path:
    """Write ``model`` (architecture config, weights, mask, scale) and ``metadata`` to ``path``."""
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "config": _json_checked("config", model.config.to_dict()),
        "metadata": _json_checked("metadata", dict(metadata or {})),
        "state_dict": {k: v.detach().to("cpu", copy=True) for k, v in model.state_dict().items()},
    }
    return atomic_write(path, lambda f: torch.save(payload, f))


def _read(path: Path, map_location) -> dict:
    if not path.is_file():
        raise FileNotFoundError(f"no encoder checkpoint at {path}")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:  # torch raises RuntimeError, EOFError, UnpicklingError, ... for bad files
        raise CheckpointError(f"cannot read encoder checkpoint {path}: the file is corrupted or truncated, or "
                              f"holds more than plain data ({type(e).__name__}: {e}); {RECREATE_HINT}") from e
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise CheckpointError(f"{path} is not an encoder checkpoint (format {found!r}, expected {FORMAT!r})")
    if payload.get("version") != VERSION:
        raise CheckpointError(f"{path} has checkpoint version {payload.get('version')!r}; this code reads "
                              f"version {VERSION}; {RECREATE_HINT}")
    missing = [k for k in ("config", "metadata", "state_dict") if not isinstance(payload.get(k), dict)]
    if missing:
        raise CheckpointError(f"{path} lacks {missing}; the file is incomplete; {RECREATE_HINT}")
    return payload


def load_autoencoder(path: Union[str, Path], map_location="cpu") -> FieldAutoencoder:
    """The :class:`FieldAutoencoder` saved at ``path``, in eval mode; its metadata is ``model.metadata``."""
    path = Path(path)
    payload = _read(path, map_location)
    try:
        model = FieldAutoencoder(AutoencoderConfig.from_dict(payload["config"]))
        model.load_state_dict(payload["state_dict"], strict=True)
    except (RuntimeError, ValueError, TypeError) as e:
        raise CheckpointError(f"the weights in {path} do not match its config ({e}); {RECREATE_HINT}") from e
    model.metadata = payload["metadata"]
    return model.to(map_location).eval()


def read_metadata(path: Union[str, Path]) -> dict:
    """The metadata stored with a checkpoint (errors, data set, settings) without building the model."""
    return _read(Path(path), "cpu")["metadata"]
