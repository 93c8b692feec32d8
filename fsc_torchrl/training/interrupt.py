"""Graceful stop on SIGINT / SIGTERM: the first signal asks the training loop to checkpoint and
stop at the next safe point (between updates or batches); a second one interrupts at once."""

from __future__ import annotations

import logging
import signal
import threading

log = logging.getLogger(__name__)

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """Context manager installing the handlers (main thread only; elsewhere it only offers
    :meth:`request`). ``requested`` tells the loop to stop."""

    def __init__(self) -> None:
        self.requested = False
        self.signal_name = None
        self._previous = {}

    def request(self, name: str = "request") -> None:
        self.requested = True
        self.signal_name = name

    def _handle(self, signum, frame) -> None:
        if self.requested:  # second signal: the user wants out now
            raise KeyboardInterrupt
        name = signal.Signals(signum).name
        log.warning("%s received: checkpointing and stopping (send it again to stop at once)", name)
        self.request(name)

    def __enter__(self) -> "StopRequest":
        if threading.current_thread() is threading.main_thread():
            for sig in SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()
