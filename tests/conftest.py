"""Shared test setup: one Taichi runtime per test process, compiled for short build times."""

import os

import pytest
import torch

from fsc_torchrl.sim import init_taichi


def pytest_configure(config):
    # Tests build many small scenes: trade some kernel speed for much shorter compiles. Under
    # pytest-xdist (`-n 2`, the README's test command) each worker is one of the two processes
    # sharing the cores: one Taichi thread each.
    threads = 1 if os.environ.get("PYTEST_XDIST_WORKER") else None
    init_taichi("cpu", threads=threads, fast_compile=True)


@pytest.fixture
def one_torch_thread():
    """One torch thread for the test (the two cores are shared with the other worker), restored
    after; a test module takes it with ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
