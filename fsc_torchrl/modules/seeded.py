"""Modules with their own ``torch.Generator`` that can travel to a spawned process.

A ``torch.Generator`` cannot be sent through ``torch.multiprocessing`` (the child fails to
rebuild it), so a collector that runs the policy in a worker process (TorchRL's
``MultiAsyncCollector``) could not start. :class:`GeneratorPickling` pickles the generator as its
device and state bytes and rebuilds it, so the copy continues the same random stream.
"""

from __future__ import annotations

import torch

_STATE = "_generator_pickled"


class GeneratorPickling:
    """Mixin for ``nn.Module`` s that keep their draws in ``self.generator``."""

    generator: torch.Generator

    def __getstate__(self) -> dict:
        state = dict(super().__getstate__())
        gen = state.pop("generator")
        state[_STATE] = (str(gen.device), gen.get_state().numpy().tobytes())
        return state

    def __setstate__(self, state: dict) -> None:
        state = dict(state)
        device, raw = state.pop(_STATE)
        super().__setstate__(state)
        self.generator = torch.Generator(device=device)
        self.generator.set_state(torch.frombuffer(bytearray(raw), dtype=torch.uint8))
