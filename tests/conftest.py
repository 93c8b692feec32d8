"""Shared test setup: one Taichi runtime per test process, compiled for short build times; the
solver pool's counts in the summary; a session that leaves a new path in the checkout fails."""

import os
from pathlib import Path

import pytest
import torch

from fsc_torchrl.sim import init_taichi


def pytest_configure(config):
    # Tests build many small scenes: trade some kernel speed for much shorter compiles. Under
    # pytest-xdist (`-n 2`, the README's test command) each worker is one of the two processes
    # sharing the cores: one Taichi thread each.
    threads = 1 if os.environ.get("PYTEST_XDIST_WORKER") else None
    init_taichi("cpu", threads=threads, fast_compile=True)
    if not hasattr(config, "workeroutput"):  # the controller (or a run without xdist)
        config._checkout_before = _checkout_paths()


# -- tests write only under tmp_path: the session fails when the checkout has a new path after it

ROOT = Path(__file__).resolve().parents[1]
#: what Python, pytest and the install write by design
UNWATCHED = {".git", ".venv", "__pycache__", ".pytest_cache"}


def _checkout_paths() -> set:
    paths = set()
    for folder, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in UNWATCHED and not d.endswith(".egg-info")]
        rel = Path(folder).relative_to(ROOT)
        paths.update(str(rel / name) for name in dirs + files)
    return paths


def _report_new_checkout_paths(session):
    before = getattr(session.config, "_checkout_before", None)
    if before is None:
        return
    new = sorted(_checkout_paths() - before)
    if new:
        shown = ", ".join(new[:10]) + (f" and {len(new) - 10} more" if len(new) > 10 else "")
        session.config._checkout_written = f"tests wrote into the checkout (only tmp_path is theirs): {shown}"
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture
def one_torch_thread():
    """One torch thread for the test (the two cores are shared with the other worker), restored
    after; a test module takes it with ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


# -- solver reuse (fsc_torchrl.sim.solver_pool): most of the suite's time is Taichi compiling
# solvers, so the summary says how many were built and how many builds reuse saved

def _pool_counts() -> tuple:
    from fsc_torchrl.sim.solver_pool import POOL
    return POOL.built, POOL.reused


def pytest_sessionfinish(session):
    if hasattr(session.config, "workeroutput"):  # a pytest-xdist worker: report to the controller
        session.config.workeroutput["solver_pool"] = _pool_counts()
    else:
        _report_new_checkout_paths(session)


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    counts = getattr(node, "workeroutput", {}).get("solver_pool")
    if counts:
        totals = getattr(node.config, "_solver_pool_totals", (0, 0))
        node.config._solver_pool_totals = tuple(t + c for t, c in zip(totals, counts))


def pytest_terminal_summary(terminalreporter, config):
    if hasattr(config, "workeroutput"):
        return
    built, reused = getattr(config, "_solver_pool_totals", None) or _pool_counts()
    terminalreporter.write_line(f"solvers: {built} built (compiled), {reused} reused (fsc_torchrl.sim.solver_pool)")
    if getattr(config, "_checkout_written", None):
        terminalreporter.write_line(config._checkout_written, red=True)
