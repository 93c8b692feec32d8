"""One training process per run directory.

Two trainers writing one ``run_dir`` (the same command started twice, or a ``resume=`` of a run
that is still going) would append every log row twice and race for each checkpoint's name. The
trainer therefore holds an exclusive ``flock`` on ``<run_dir>/.lock`` from its construction to
the end of its run; a second one fails at once, naming the process that holds it. The kernel
drops the lock when its holder exits, however it exits, so a killed run never leaves a stale lock.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

LOCK_FILE = ".lock"


class RunDirInUse(RuntimeError):
    """Another process trains into this run directory."""


class RunDirLock:
    """The exclusive lock of ``run_dir`` (created if missing), held until :meth:`release`."""

    def __init__(self, run_dir) -> None:
        run_dir = Path(run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        self.path = run_dir / LOCK_FILE
        self._fh = open(self.path, "a+")
        try:
            fcntl.flock(self._fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._fh.seek(0)
            holder = self._fh.read().strip() or "unknown"
            self._fh.close()
            raise RunDirInUse(f"run_dir={str(run_dir)!r} is in use by another training process (pid {holder}); "
                              "wait for it to end, stop it (SIGINT/SIGTERM checkpoint it), or choose another run_dir")
        self._fh.seek(0)
        self._fh.truncate()
        self._fh.write(f"{os.getpid()}\n")
        self._fh.flush()

    @property
    def held(self) -> bool:
        return not self._fh.closed

    def release(self) -> None:
        if self.held:
            fcntl.flock(self._fh, fcntl.LOCK_UN)
            self._fh.close()
