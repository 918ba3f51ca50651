"""The tick frames waiting for their entities' turns, and the thread that builds and sends them to the recording.

The 50 Hz tick only appends its frame (:class:`PendingFrames`); picking each entity's rows out
of the frames, turning them into Arrow columns and handing them to Rerun (``send_columns``:
0.3-1 ms a call, measured with ``mrmc bench loop``) happens on :class:`ChunkSender`'s thread, in
the order the tick handed them over, while the tick thread sleeps until its next deadline. So
logging costs the tick one append and one hand-over, and the chunks reach the file with the same
content as when they are built and sent from the tick itself (``[log] send_thread = false`` does
exactly that, for comparison: ``mrmc bench loop --compare-send``).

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

# Hand-overs waiting beyond this many (about 10 s of the daemon's one a tick) mean the thread
# cannot keep up: warned once; nothing is dropped (a recording keeps every row).
BACKLOG_WARNING = 500
# The last this many sends' durations are kept for the benchmarks (a ring, not the whole session).
SEND_TIMING_WINDOW = 4096
_STOP = object()


class PendingFrames:
    """The tick frames some entity has not sent yet; each entity takes, on its turn, the frames
    since its own last turn (a list of references: no row is built on the tick's thread).

    Args:
        entities: how many entities take from it (numbered 0 ..).
    """

    def __init__(self, entities: int) -> None:
        self._frames: list[Any] = []
        self._base = 0  # the index, in the whole session, of self._frames[0]
        self._taken = [0] * entities  # per entity: the session index of its first frame not taken

    def append(self, frame: Any) -> None:
        self._frames.append(frame)

    def take(self, entity: int) -> list[Any]:
        frames = self._frames[self._taken[entity] - self._base:]
        self._taken[entity] = self._base + len(self._frames)
        return frames

    def trim(self) -> None:
        """Forget the frames every entity has taken."""
        low = min(self._taken)
        if low > self._base:
            del self._frames[:low - self._base]
            self._base = low


class Rows:
    """One entity's rows picked out of some frames: ticks, times, and one value per row."""

    __slots__ = ("rows", "t_ns", "ticks")

    def __init__(self, frames: list[tuple[int, Any]], row: Callable[[Any], Any]) -> None:
        """``frames`` as ``(t_ns, frame)``; ``row(frame)`` is the entity's value, None for no row."""
        self.ticks: list[int] = []
        self.t_ns: list[int] = []
        self.rows: list[Any] = []
        for t, frame in frames:
            value = row(frame)
            if value is not None:
                self.ticks.append(frame.tick)
                self.t_ns.append(t)
                self.rows.append(value)

    def __len__(self) -> int:
        return len(self.ticks)


def time_columns(rr: Any, ticks: Any, t_ns: Any, repeat: int = 1) -> list[Any]:
    """The "tick" and "time" index columns of a chunk (each row ``repeat`` times)."""
    k = np.asarray(ticks, dtype=np.int64)
    t = np.asarray(t_ns, dtype=np.int64)
    if repeat > 1:
        k, t = np.repeat(k, repeat), np.repeat(t, repeat)
    return [rr.TimeColumn("tick", sequence=k), rr.TimeColumn("time", duration=t.astype("timedelta64[ns]"))]


class ChunkSender:
    """Runs send jobs in order, on a thread of its own (``threaded=True``) or inline.

    Args:
        threaded: False runs each job inside :meth:`submit` (the tick pays for it).
    """

    def __init__(self, *, threaded: bool = True) -> None:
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

    def submit(self, *jobs: Callable[[], None]) -> None:
        """Run ``jobs`` in order after everything submitted before (one wake-up of the thread)."""
        if self._thread is None:
            self._execute(jobs)
            return
        self._queue.put(jobs)
        backlog = self._queue.qsize()
        if backlog > self.max_backlog:
            self.max_backlog = backlog
            if backlog > BACKLOG_WARNING and not self._warned_backlog:
                self._warned_backlog = True
                log.warning("the recording's sender is %d ticks behind the robot loop", backlog)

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
            jobs = self._queue.get()
            if jobs is _STOP:
                return
            self._execute(jobs)

    def _execute(self, jobs: tuple[Callable[[], None], ...]) -> None:
        for job in jobs:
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
