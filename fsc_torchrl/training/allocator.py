"""glibc ``malloc`` settings that keep the memory of large freed tensors for reuse.

By default glibc serves blocks above a dynamic threshold (128 KiB at first) with ``mmap`` and
gives them back to the OS on ``free``, and trims the top of the heap beyond 128 KiB. A training
update allocates and frees the same multi-megabyte temporaries every time (e.g. the twin critics'
``[2, 2, K, M, 128]`` activations of the SD3 targets, ~5 MB each at the cpu preset), so the
kernel hands out and zero-fills fresh pages on every update, a large share of a two-step SD3
update at the cpu preset (figures: docs/design/measurements.md).
:func:`keep_freed_memory_for_reuse` raises the three thresholds at run time.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging

log = logging.getLogger(__name__)

#: ``mallopt`` parameter numbers of glibc's ``<malloc.h>``
M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3
#: blocks below this size come from the heap (32 MiB: glibc's maximum on 64-bit systems)
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024
#: free memory at the top of the heap kept before it is returned to the OS
TRIM_THRESHOLD_BYTES = 1024 * 1024 * 1024
#: extra memory requested from the OS whenever the heap grows
TOP_PAD_BYTES = 64 * 1024 * 1024

_applied: bool | None = None


def keep_freed_memory_for_reuse() -> bool:
    """Make glibc keep freed blocks up to 32 MiB in the process for reuse (``mallopt``).

    Sets ``M_MMAP_THRESHOLD`` to 32 MiB, ``M_TRIM_THRESHOLD`` to 1 GiB and ``M_TOP_PAD`` to
    64 MiB, the same as the environment variables ``MALLOC_MMAP_THRESHOLD_``,
    ``MALLOC_TRIM_THRESHOLD_`` and ``MALLOC_TOP_PAD_`` would at start-up. The process then keeps
    up to ~1 GiB of freed memory instead of returning it to the OS. Idempotent; a no-op off glibc.

    Returns
    -------
    bool
        True if the settings are in force (glibc), False otherwise.
    """
    global _applied
    if _applied is not None:
        return _applied
    _applied = False
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (musl, macOS, Windows)
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    settings = ((M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES), (M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES),
                (M_TOP_PAD, TOP_PAD_BYTES))
    _applied = all(mallopt(param, value) == 1 for param, value in settings)
    if not _applied:
        log.warning("mallopt refused the allocator settings; large temporaries stay mmap-backed")
    return _applied
