"""Shared test setup: one Taichi runtime per test process, compiled for short build times."""

from fsc_torchrl.sim import init_taichi


def pytest_configure(config):
    # Tests build many small scenes: trade some kernel speed for much shorter compiles.
    init_taichi("cpu", fast_compile=True)
