"""SIGINT/SIGTERM as a stop request: every long-running process ends its loop cleanly.

A loop polls the event between ticks, so sessions, endpoints and recordings close in
``finally`` instead of dying mid-tick. Off the main thread (tests calling ``main`` from a
worker) signals cannot be installed, and the event only stops what sets it.
"""

from __future__ import annotations

import logging
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

log = logging.getLogger(__name__)


@contextmanager
def stop_on_signals(what: str, stop: threading.Event | None = None) -> Iterator[threading.Event]:
    """Yield an event that SIGINT or SIGTERM sets (logging ``what`` is stopping)."""
    stop = stop if stop is not None else threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum: int, _frame: object) -> None:
        # SIGINT is the person's own Ctrl-C (or the demo ending its teacher): telling them is noise.
        # A SIGTERM came from elsewhere, so it is said.
        log.log(logging.DEBUG if signum == signal.SIGINT else logging.INFO, "%s: %s, stopping", what,
                signal.Signals(signum).name)
        stop.set()

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
