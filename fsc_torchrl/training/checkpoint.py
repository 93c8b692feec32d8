"""Atomic, verified checkpoints of a run: ``<run_dir>/checkpoints/ckpt_<frames>/``.

A checkpoint is a folder::

    ckpt_000000012000/
        state.pt          networks, optimisers, target networks, counters, RNG states, builder state
        replay_<name>/    each replay buffer's ``ReplayBuffer.dumps`` (storage, sampler, writer)
        manifest.json     size (and sha256) of every other file, written last

It is written into a temporary sibling folder and moved into place with ``os.replace`` (a
rename, atomic on POSIX), so a crash leaves either the previous checkpoints or a complete new
one. Loading checks every file against the manifest, so a truncated or altered file is
detected (:class:`CheckpointError`, naming the file). The newest ``keep`` checkpoints are kept;
:func:`load_latest` falls back to the older one when the newest fails the check.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import torch

log = logging.getLogger(__name__)

CHECKPOINTS_DIR = "checkpoints"
STATE_FILE = "state.pt"
MANIFEST_FILE = "manifest.json"
PREFIX = "ckpt_"
TMP_SUFFIX = ".tmp"
FORMAT_VERSION = 1
_HASH_CHUNK = 1 << 20


class CheckpointError(RuntimeError):
    """A checkpoint is missing, incomplete or corrupt."""


def checkpoints_dir(run_dir) -> Path:
    return Path(run_dir) / CHECKPOINTS_DIR


def list_checkpoints(run_dir) -> List[Path]:
    """Complete (renamed) checkpoint folders of a run, oldest first."""
    root = checkpoints_dir(run_dir)
    if not root.is_dir():
        return []
    found = [p for p in root.iterdir() if p.is_dir() and p.name.startswith(PREFIX) and not p.name.endswith(TMP_SUFFIX)]
    return sorted(found, key=lambda p: p.name)


def remove_partial_checkpoints(run_dir) -> List[Path]:
    """Delete the half-written checkpoint folders (``*.tmp``) a killed writer left behind (they
    can hold a whole replay buffer); returns what was deleted. Only for the process that holds
    the run directory's lock (:mod:`.run_lock`): nobody else can be writing one."""
    root = checkpoints_dir(run_dir)
    partial = sorted(p for p in root.iterdir() if p.is_dir() and p.name.endswith(TMP_SUFFIX)) if root.is_dir() else []
    for path in partial:
        shutil.rmtree(path)
    return partial


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(_HASH_CHUNK), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _files(folder: Path) -> List[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file() and p.name != MANIFEST_FILE)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def save_checkpoint(run_dir, frames: int, state: dict, buffers: Optional[Dict[str, object]] = None, *,
                    keep: int = 2, checksum: bool = True) -> Path:
    """Write a checkpoint of ``state`` (a torch-saveable dict) and ``buffers`` (name -> TorchRL
    replay buffer) atomically; keep the newest ``keep``; return its folder."""
    root = checkpoints_dir(run_dir)
    root.mkdir(parents=True, exist_ok=True)
    final = root / f"{PREFIX}{int(frames):012d}"
    if final.exists():
        try:  # already saved at this frame count (e.g. a periodic save, then an interrupt)
            verify_checkpoint(final)
            return final
        except CheckpointError:
            shutil.rmtree(final)
    tmp = root / f"{final.name}.{os.getpid()}{TMP_SUFFIX}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    empty = []
    with open(tmp / STATE_FILE, "wb") as fh:
        torch.save(state, fh)
        fh.flush()
        os.fsync(fh.fileno())
    for name, buffer in (buffers or {}).items():
        if len(buffer) == 0:
            empty.append(name)  # TorchRL cannot dump a storage that was never written
        else:
            buffer.dumps(tmp / f"replay_{name}")
    manifest = {
        "format": FORMAT_VERSION,
        "frames": int(frames),
        "empty_buffers": empty,
        "files": {str(p.relative_to(tmp)): {"size": p.stat().st_size, **({"sha256": _sha256(p)} if checksum else {})}
                  for p in _files(tmp)},
    }
    with open(tmp / MANIFEST_FILE, "w") as fh:
        json.dump(manifest, fh, indent=1)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, final)
    _fsync_dir(root)
    for old in list_checkpoints(run_dir)[:-int(keep)]:
        shutil.rmtree(old, ignore_errors=True)
    return final


def verify_checkpoint(path, only: Optional[List[str]] = None) -> dict:
    """The manifest of checkpoint folder ``path`` after checking every file (or the files of
    ``only``, paths relative to it); CheckpointError naming the first missing, truncated or
    altered file."""
    path = Path(path)
    manifest_file = path / MANIFEST_FILE
    if not manifest_file.is_file():
        raise CheckpointError(f"checkpoint {path} has no {MANIFEST_FILE} (incomplete write?)")
    try:
        manifest = json.loads(manifest_file.read_text())
    except json.JSONDecodeError as err:
        raise CheckpointError(f"checkpoint {path}: {MANIFEST_FILE} is corrupt ({err})") from err
    for rel, expected in manifest["files"].items():
        if only is not None and rel not in only:
            continue
        file = path / rel
        if not file.is_file():
            raise CheckpointError(f"checkpoint {path}: {rel} is missing")
        size = file.stat().st_size
        if size != expected["size"]:
            raise CheckpointError(f"checkpoint {path}: {rel} has {size} bytes, the manifest says "
                                  f"{expected['size']} (truncated or overwritten)")
        if "sha256" in expected and _sha256(file) != expected["sha256"]:
            raise CheckpointError(f"checkpoint {path}: {rel} fails its sha256 check (corrupt)")
    return manifest


def load_checkpoint(path, buffers: Optional[Dict[str, object]] = None, map_location="cpu") -> dict:
    """Verify checkpoint folder ``path``, load its replay buffers into ``buffers`` (same names)
    and return its state dict."""
    path = Path(path)
    # without buffers to fill, only the state file matters (replay dumps can be gigabytes)
    manifest = verify_checkpoint(path, only=None if buffers else [STATE_FILE])
    # our own file, verified above: it holds TensorDicts and RNG states, not only weights
    state = torch.load(path / STATE_FILE, map_location=map_location, weights_only=False)
    for name, buffer in (buffers or {}).items():
        folder = path / f"replay_{name}"
        if name in manifest.get("empty_buffers", []):
            continue
        if not folder.is_dir():
            raise CheckpointError(f"checkpoint {path} has no replay buffer {name!r}")
        buffer.loads(folder)
    return state


def load_latest(run_dir, buffers: Optional[Dict[str, object]] = None, map_location="cpu") -> Tuple[Path, dict]:
    """Load the newest checkpoint of ``run_dir`` that passes its check; a corrupt newer one is
    reported (logged) and skipped. CheckpointError if none is valid."""
    candidates = list_checkpoints(run_dir)
    if not candidates:
        raise CheckpointError(f"no checkpoint under {checkpoints_dir(run_dir)}")
    errors = []
    for path in reversed(candidates):
        try:
            verify_checkpoint(path)
        except CheckpointError as err:
            log.error("skipping corrupt checkpoint: %s", err)
            errors.append(str(err))
            continue
        if errors:
            log.warning("resuming from the previous checkpoint %s", path.name)
        return path, load_checkpoint(path, buffers, map_location)
    raise CheckpointError("every checkpoint of the run is corrupt: " + "; ".join(errors))


def resolve_checkpoint(path) -> Path:
    """A checkpoint folder from a run dir (its newest valid checkpoint), a checkpoint folder or
    its ``state.pt``."""
    path = Path(path)
    if path.is_file() and path.name == STATE_FILE:
        path = path.parent
    if (path / MANIFEST_FILE).is_file() or (path / STATE_FILE).is_file():
        return path
    candidates = list_checkpoints(path)
    if not candidates:
        raise CheckpointError(f"{path} is neither a checkpoint nor a run directory with checkpoints")
    for candidate in reversed(candidates):
        try:
            verify_checkpoint(candidate)
            return candidate
        except CheckpointError as err:
            log.error("skipping corrupt checkpoint: %s", err)
    raise CheckpointError(f"every checkpoint under {checkpoints_dir(path)} is corrupt")
