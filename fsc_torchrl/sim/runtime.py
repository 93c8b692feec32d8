"""The one Taichi runtime of a process.

Taichi allows one ``ti.init`` per process (a second one silently invalidates every field), so
all of fsc_torchrl goes through :func:`init_taichi`: the first call initialises, later calls
with compatible arguments return the same runtime, and conflicting ones raise.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Optional

import taichi as ti

ARCHS = ("cpu", "cuda", "gpu", "auto")


@dataclass(frozen=True)
class Runtime:
    arch: str  #: "cpu" or "cuda"/"vulkan"/... as Taichi chose
    threads: Optional[int]  #: CPU worker threads (None on GPU)

    @property
    def is_gpu(self) -> bool:
        return self.arch != "cpu"


_RUNTIME: Optional[Runtime] = None


def available_cores() -> int:
    """Cores this process may use (respects CPU affinity, e.g. in containers)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


def init_taichi(arch: str = "cpu", threads: Optional[int] = None, debug: bool = False,
                fast_compile: bool = False) -> Runtime:
    """Initialise Taichi once for this process and return the runtime description.

    Parameters
    ----------
    arch:
        ``"cpu"``, ``"cuda"``, ``"gpu"`` (any GPU backend) or ``"auto"`` (GPU if present).
    threads:
        CPU worker threads; default: the cores available to this process. Ignored on GPU.
    debug:
        Taichi debug mode (bounds checks; slow).
    fast_compile:
        Skip Taichi's advanced optimisations: kernels compile several times faster and run
        somewhat slower (docs/design/measurements.md). For tests and short scripts.
    """
    global _RUNTIME
    if arch not in ARCHS:
        raise ValueError(f"unknown arch {arch!r}; valid: {ARCHS}")
    if threads is not None and (int(threads) != threads or threads < 1):
        raise ValueError(f"threads must be a positive integer, got {threads!r}")
    if _RUNTIME is not None:
        wanted_gpu = arch in ("cuda", "gpu")
        if (arch == "cpu" and _RUNTIME.is_gpu) or (wanted_gpu and not _RUNTIME.is_gpu):
            raise RuntimeError(
                f"Taichi is already initialised on {_RUNTIME.arch!r} in this process; it cannot be "
                f"re-initialised on {arch!r} (start a new process)"
            )
        if threads is not None and not _RUNTIME.is_gpu and threads != _RUNTIME.threads:
            raise RuntimeError(
                f"Taichi already runs with {_RUNTIME.threads} CPU threads; asked for {threads}"
            )
        return _RUNTIME
    n_threads = int(threads) if threads is not None else available_cores()
    ti_arch = {"cpu": ti.cpu, "cuda": ti.cuda, "gpu": ti.gpu, "auto": ti.gpu}[arch]
    kwargs = dict(default_fp=ti.f32, default_ip=ti.i32, debug=debug, log_level=ti.WARN, random_seed=0,
                  advanced_optimization=not fast_compile)
    if arch == "auto":
        # ti.gpu falls back to the CPU when no GPU backend is present.
        ti.init(arch=ti_arch, cpu_max_num_threads=n_threads, **kwargs)
    elif arch == "cpu":
        ti.init(arch=ti.cpu, cpu_max_num_threads=n_threads, **kwargs)
    else:
        ti.init(arch=ti_arch, **kwargs)
    chosen = str(ti.lang.impl.current_cfg().arch).split(".")[-1]
    if arch in ("cuda", "gpu") and chosen in ("x64", "arm64"):
        raise RuntimeError(f"arch={arch!r} was requested but Taichi found no GPU backend")
    is_cpu = chosen in ("x64", "arm64")
    _RUNTIME = Runtime(arch="cpu" if is_cpu else chosen, threads=n_threads if is_cpu else None)
    return _RUNTIME


def current_runtime() -> Optional[Runtime]:
    return _RUNTIME
