"""Rows buffered per entity, and the thread that sends them to the recording as column chunks.

The 50 Hz tick only appends a row per entity (a few microseconds each); turning the buffered
rows into Arrow columns and handing them to Rerun (``send_columns``: 0.3-1 ms a call, measured
with ``mrmc bench loop``) happens on :class:`ChunkSender`'s thread, in the order the tick
handed them over, while the tick thread sleeps until its next deadline. So logging costs the
tick only its appends, and the chunks reach the file in the same order and with the same
content as when they were sent from the tick itself (``[log] send_thread = false`` does exactly
that, for comparison: ``mrmc bench loop --compare-send``).

Failure: an exception in a send is logged (the first of each kind) and counted in
:attr:`ChunkSender.failures`; the thread goes on with the next chunk, and the robot loop never
sees it. ``close()`` sends everything handed over before it returns.
"""

from __future__ import annotations

import collections
import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

# Chunks waiting beyond this many (about 10 s of the daemon's ~1 send per tick) mean the thread
# cannot keep up: warned once; nothing is dropped (a recording keeps every row).
BACKLOG_WARNING = 500
# The last this many sends' durations are kept for the benchmarks (a ring, not the whole session).
SEND_TIMING_WINDOW = 4096
_STOP = object()


class Rows:
    """One entity's rows waiting for their turn: ticks, times, and one value per tick."""

    __slots__ = ("rows", "t_ns", "ticks")

    def __init__(self) -> None:
        self.ticks: list[int] = []
        self.t_ns: list[int] = []
        self.rows: list[Any] = []

    def add(self, tick: int, t_ns: int, row: Any) -> None:
        self.ticks.append(tick)
        self.t_ns.append(t_ns)
        self.rows.append(row)

    def __len__(self) -> int:
        return len(self.ticks)

    def take(self) -> Rows:
        """The rows so far, as a new object; this one starts empty (no copy: the lists move)."""
        taken = Rows()
        taken.ticks, taken.t_ns, taken.rows = self.ticks, self.t_ns, self.rows
        self.ticks, self.t_ns, self.rows = [], [], []
        return taken

    def tick_array(self) -> np.ndarray:
        return np.asarray(self.ticks, dtype=np.int64)

    def duration_array(self) -> np.ndarray:
        return np.asarray(self.t_ns, dtype=np.int64).astype("timedelta64[ns]")


class ChunkSender:
    """Runs send jobs in order, on a thread of its own (``threaded=True``) or inline.

    Args:
        threaded: False runs each job inside :meth:`submit` (the tick pays for it).
    """

    def __init__(self, *, threaded: bool = True) -> None:
        self.threaded = threaded
        self.sent = 0
        self.failures = 0
        self.max_backlog = 0
        self.send_ms: collections.deque[float] = collections.deque(maxlen=SEND_TIMING_WINDOW)
        self._failure_kinds: set[str] = set()
        self._warned_backlog = False
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        if threaded:
            self._thread = threading.Thread(target=self._run, name="mrmc-log-sender", daemon=True)
            self._thread.start()

    def submit(self, job: Callable[[], None]) -> None:
        if self._thread is None:
            self._execute(job)
            return
        self._queue.put(job)
        backlog = self._queue.qsize()
        if backlog > self.max_backlog:
            self.max_backlog = backlog
            if backlog > BACKLOG_WARNING and not self._warned_backlog:
                self._warned_backlog = True
                log.warning("the recording's sender is %d chunks behind the robot loop", backlog)

    def close(self, timeout_s: float = 10.0) -> None:
        """Send everything submitted so far, then stop the thread (at most ``timeout_s``)."""
        thread, self._thread = self._thread, None
        if thread is None:
            return
        self._queue.put(_STOP)
        thread.join(timeout_s)
        if thread.is_alive():
            log.error("the recording's sender did not finish within %.0f s; its last chunks may be missing",
                      timeout_s)

    def _run(self) -> None:
        while True:
            job = self._queue.get()
            if job is _STOP:
                return
            self._execute(job)

    def _execute(self, job: Callable[[], None]) -> None:
        t0 = time.perf_counter_ns()
        try:
            job()
            self.sent += 1
        except Exception as exc:  # a failed chunk must never reach the robot loop
            self.failures += 1
            kind = type(exc).__name__
            if kind not in self._failure_kinds:
                self._failure_kinds.add(kind)
                log.error("a recording chunk could not be sent (%s: %s); later %s failures are only counted",
                          kind, exc, kind)
        self.send_ms.append((time.perf_counter_ns() - t0) / 1e6)
