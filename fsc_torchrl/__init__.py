"""fsc_torchrl: learning controllers of coupled solid-fluid systems with TorchRL.

Layers (each depends only on the ones above it):

- :mod:`fsc_torchrl.sim` -- batched MLS-MPM simulation in Taichi (no torch, no RL).
"""

__version__ = "0.1.0"
