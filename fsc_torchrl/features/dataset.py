"""An on-disk set of velocity fields for autoencoder training, written in resumable rounds.

Layout of a store folder::

    manifest.json               format, env, settings, field shape, completed rounds
    mask.npy                    bool [*grid]: the boundary mask (fsc_torchrl.features.geometry)
    train/round_00000.npy       float16 [n, C, *grid] (m/s), one shard per split and round
    val/round_00000.npy

A round is one batch of episodes (one per env). Shards and then the manifest are written
atomically (temporary file + ``os.replace``), and only rounds listed in the manifest count, so
an interrupted collection resumes after its last complete round. The train/validation split
is by episode (frames of one episode are strongly correlated) and fixed by the seed:
:func:`is_validation_episode`.
"""

import json
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from .atomic import atomic_write

FORMAT, VERSION = "fsc_torchrl.fields", 1
SPLITS = ("train", "val")
STORAGE_DTYPE = np.float16  # m/s; |v| stays far below float16's 65504, 3 significant digits suffice
SPLIT_BLOCK = 10  #: episodes per block; each block holds round(val_fraction * SPLIT_BLOCK) validation episodes
SPLIT_SALT = 0x5EED  # separates the split's random stream from the collection's


def is_validation_episode(episode: int, seed: int, val_fraction: float) -> bool:
    """Whether episode ``episode`` belongs to the validation split: in every block of
    :data:`SPLIT_BLOCK` consecutive episodes, a seeded choice of ``round(val_fraction * SPLIT_BLOCK)``."""
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in [0, 1), got {val_fraction!r}")
    block, slot = divmod(int(episode), SPLIT_BLOCK)
    n_val = int(round(val_fraction * SPLIT_BLOCK))
    chosen = np.random.default_rng([int(seed), block, SPLIT_SALT]).permutation(SPLIT_BLOCK)[:n_val]
    return bool(slot in chosen)


class FieldStore:
    """A field store folder (see the module docstring). Use :meth:`create_or_resume` or :meth:`open`."""

    def __init__(self, root, manifest: dict):
        self.root = Path(root)
        self.manifest = manifest

    # -- creation ---------------------------------------------------------------------------------
    @classmethod
    def create_or_resume(cls, root, env: str, settings: dict, field_shape, mask: np.ndarray) -> "FieldStore":
        """Open ``root`` to continue a collection with the same ``env``/``settings``/geometry, or start one.

        ``settings`` (JSON-able) must match the stored ones exactly: resuming with other
        settings would mix two data distributions, so it raises a ValueError naming the keys."""
        root = Path(root)
        field_shape = [int(s) for s in field_shape]
        mask = np.asarray(mask, dtype=bool)
        if tuple(mask.shape) != tuple(field_shape[1:]):
            raise ValueError(f"mask shape {mask.shape} does not match the field grid {field_shape[1:]}")
        if (root / "manifest.json").is_file():
            store = cls.open(root)
            m = store.manifest
            stored = {"env": m["env"], "field_shape": m["field_shape"], **m["settings"]}
            wanted = {"env": env, "field_shape": field_shape, **json.loads(json.dumps(settings))}
            differ = sorted(k for k in set(stored) | set(wanted) if stored.get(k) != wanted.get(k))
            if differ or not np.array_equal(store.mask, mask):
                what = differ or ["mask"]
                raise ValueError(f"{root} holds a collection with other settings ({what}: stored "
                                 f"{[stored.get(k) for k in differ]}, asked {[wanted.get(k) for k in differ]}); "
                                 f"use another out_dir or delete it")
            return store
        manifest = {"format": FORMAT, "version": VERSION, "env": env, "field_shape": field_shape,
                    "settings": json.loads(json.dumps(settings)), "rounds": []}
        store = cls(root, manifest)
        atomic_write(root / "mask.npy", lambda f: np.save(f, mask))
        store._write_manifest()
        return store

    @classmethod
    def open(cls, root) -> "FieldStore":
        root = Path(root)
        path = root / "manifest.json"
        if not path.is_file():
            raise FileNotFoundError(f"no field store at {root} (no manifest.json); collect one with "
                                    f"recipes/collect_fields.py")
        try:
            manifest = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise ValueError(f"{path} is corrupted ({e}); delete the store and collect again") from e
        if manifest.get("format") != FORMAT or manifest.get("version") != VERSION:
            raise ValueError(f"{path} is not a field store of format {FORMAT!r} version {VERSION}")
        return cls(root, manifest)

    # -- contents ---------------------------------------------------------------------------------
    @property
    def env(self) -> str:
        return self.manifest["env"]

    @property
    def field_shape(self) -> tuple:
        return tuple(self.manifest["field_shape"])

    @property
    def mask(self) -> np.ndarray:
        return np.load(self.root / "mask.npy")

    @property
    def rounds_done(self) -> int:
        return len(self.manifest["rounds"])

    def frames(self, split: str) -> int:
        self._check_split(split)
        return sum(r["frames"][split] for r in self.manifest["rounds"])

    def shard_path(self, split: str, index: int) -> Path:
        return self.root / split / f"round_{index:05d}.npy"

    def write_round(self, index: int, frames: Dict[str, np.ndarray], info: Optional[dict] = None) -> None:
        """Store round ``index`` (the next one): ``frames[split]`` ``[n, C, *grid]`` for each split."""
        if index != self.rounds_done:
            raise ValueError(f"round {index} written out of order: {self.rounds_done} rounds are stored")
        counts = {}
        for split in SPLITS:
            arr = np.asarray(frames.get(split, np.zeros((0,) + self.field_shape)), dtype=STORAGE_DTYPE)
            if arr.shape[1:] != self.field_shape:
                raise ValueError(f"{split} frames must be [n, {self.field_shape}], got {arr.shape}")
            atomic_write(self.shard_path(split, index), lambda f, a=arr: np.save(f, a))
            counts[split] = int(arr.shape[0])
        self.manifest["rounds"].append({"index": index, "frames": counts, **(info or {})})
        self._write_manifest()

    def load(self, split: str, max_frames: Optional[int] = None) -> np.ndarray:
        """All frames of ``split`` (float16 ``[N, C, *grid]``, m/s), round order; at most ``max_frames``."""
        self._check_split(split)
        parts: List[np.ndarray] = []
        total = 0
        for r in self.manifest["rounds"]:
            if max_frames is not None and total >= max_frames:
                break
            if r["frames"][split]:
                arr = np.load(self.shard_path(split, r["index"]), mmap_mode="r")
                take = arr if max_frames is None else arr[: max_frames - total]
                parts.append(np.asarray(take))
                total += len(take)
        return np.concatenate(parts) if parts else np.zeros((0,) + self.field_shape, dtype=STORAGE_DTYPE)

    def _write_manifest(self) -> None:
        text = json.dumps(self.manifest, indent=1).encode()
        atomic_write(self.root / "manifest.json", lambda f: f.write(text))

    @staticmethod
    def _check_split(split: str) -> None:
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; valid: {list(SPLITS)}")
