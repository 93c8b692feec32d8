"""Reuse of built solvers within one process.

Taichi compiles an :class:`MPMSolver`'s kernels for that one instance (they are methods of
``@ti.data_oriented`` objects over the instance's own fields, and Taichi 1.7.4's offline cache
never hits for them; docs/design/measurements.md): building a scene and taking its first step
costs 5–16 s of compilation, which is most of the time of the test suite and of scripts and
notebooks that build the same env again after dropping one. Taichi 1.7 does not give a
dropped solver's memory back either (measured: docs/design/measurements.md), so a solver that
nobody references any more keeps costing its memory while its compiled kernels are lost.

:func:`acquire_solver` keeps every solver it builds. When a caller asks for a solver of the same
layout, configuration, env count and sampling grid as one that only this pool still references,
it hands that one back, re-initialised by :meth:`MPMSolver.reinitialise` to the state of a new
solver (``tests/test_solver_pool.py`` checks every Taichi field of a reused solver, after a reset,
against a new one's). A solver is free when its reference count is back to the count it had
when the pool built it: anything else that still holds it (an env, a user's variable, a
renderer) keeps it out of reuse.
"""

from __future__ import annotations

import gc
import sys
from dataclasses import dataclass
from typing import Optional, Sequence

from .config import SolverConfig
from .scene import SceneLayout
from .solver import MPMSolver


@dataclass
class _Entry:
    solver: MPMSolver
    key: tuple  #: (config, num_envs, sample_res): hashable; the layout is compared apart
    free_refcount: int  #: its :func:`_references` when only the pool holds it


class SolverPool:
    """The solvers one process built, for reuse by :func:`acquire_solver`."""

    def __init__(self):
        self._entries: list[_Entry] = []
        self.enabled = True
        self.built = 0  #: solvers built (compiled)
        self.reused = 0  #: requests served by a solver built before

    def acquire(self, layout: SceneLayout, config: SolverConfig, num_envs: int,
                sample_res: Optional[Sequence[int]] = None) -> MPMSolver:
        if not self.enabled:
            self.built += 1
            return MPMSolver(layout, config, num_envs, sample_res=sample_res)
        key = (config, int(num_envs), None if sample_res is None else tuple(int(n) for n in sample_res))
        solver = self._take_free(layout, key)
        if solver is not None:
            self.reused += 1
            return solver
        self.built += 1
        # built inside the entry, so that no local name holds it while its free count is taken
        entry = _Entry(MPMSolver(layout, config, num_envs, sample_res=sample_res), key, 0)
        entry.free_refcount = _references(entry)
        self._entries.append(entry)
        return entry.solver

    def _take_free(self, layout: SceneLayout, key: tuple) -> Optional[MPMSolver]:
        matching = [e for e in self._entries if e.key == key and e.solver.layout == layout]
        if not matching:
            return None
        free = [e for e in matching if _references(e) <= e.free_refcount]
        if not free:
            gc.collect()  # envs die in reference cycles: collect them before deciding
            free = [e for e in matching if _references(e) <= e.free_refcount]
        if not free:
            return None
        free[0].solver.reinitialise()
        return free[0].solver

    def clear(self) -> None:
        """Forget every solver (those still in use stay valid; the others are lost)."""
        self._entries.clear()


def _references(entry: _Entry) -> int:
    """The reference count of the entry's solver, measured the same way at every call."""
    return sys.getrefcount(entry.solver)


#: the process's pool (Taichi has one runtime per process, see runtime.py)
POOL = SolverPool()


def acquire_solver(layout: SceneLayout, config: SolverConfig = SolverConfig(), num_envs: int = 1,
                   sample_res: Optional[Sequence[int]] = None) -> MPMSolver:
    """An :class:`MPMSolver` for these arguments: one built before and no longer referenced,
    re-initialised, or a new one. Same arguments as :class:`MPMSolver`."""
    return POOL.acquire(layout, config, num_envs, sample_res)


def set_solver_reuse(enabled: bool) -> None:
    """Turn reuse on (the default) or off for the solvers acquired from now on; off, every
    :func:`acquire_solver` builds (and compiles) a new solver and the pool keeps none."""
    POOL.enabled = bool(enabled)
    if not enabled:
        POOL.clear()
