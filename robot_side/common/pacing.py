"""The one pacing object every fixed-rate loop shares (the daemon's 50 Hz, teleop's 1 kHz).

Deadlines are absolute on the monotonic clock (``time.perf_counter_ns``), so a late tick does
not shift every later one. The pacer sleeps until shortly before the deadline (the OS sleep
overshoots by tens to hundreds of microseconds) and busy-spins the rest. A tick that finds
itself more than a whole period late is an *overrun*: it is counted and the schedule is
re-anchored to now, because catching up with a burst of back-to-back ticks would send the
robot a burst of commands.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass


@dataclass
class SectionStats:
    """Accumulated durations of one named part of the tick (e.g. "logging")."""

    count: int = 0
    total_s: float = 0.0
    last_s: float = 0.0
    max_s: float = 0.0

    @property
    def mean_s(self) -> float:
        return self.total_s / self.count if self.count else 0.0


class RatePacer:
    """Deadline pacing at ``rate_hz`` with overrun counting and timed sections.

    Call :meth:`wait_next` once per tick, after the tick's work. The first call only
    anchors the schedule (it returns at once).

    Attributes:
        rate_hz: ticks per second.
        period_ns: the nominal period.
        ticks: number of completed :meth:`wait_next` calls after the first.
        late: ticks whose deadline had already passed when :meth:`wait_next` was called.
        overruns: ticks more than a whole period late (the schedule was re-anchored).
        late_by_max_s: the worst lateness seen at a deadline.
        last_period_s: actual time between the two most recent tick starts.
        last_period_error_s: ``last_period_s`` minus the nominal period.
    """

    def __init__(self, rate_hz: float, *, spin_s: float = 0.0005) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        if spin_s < 0:
            raise ValueError(f"spin_s must be >= 0, got {spin_s}")
        self.rate_hz = float(rate_hz)
        self.period_ns = int(round(1e9 / self.rate_hz))
        self.spin_ns = int(spin_s * 1e9)
        self.sections: dict[str, SectionStats] = {}
        self.reset()

    @property
    def period_s(self) -> float:
        return self.period_ns / 1e9

    def reset(self) -> None:
        """Forget the schedule and all counters; the next :meth:`wait_next` re-anchors."""
        self._deadline_ns: int | None = None
        self._last_start_ns: int | None = None
        self.ticks = 0
        self.late = 0
        self.overruns = 0
        self.late_by_max_s = 0.0
        self.last_period_s = 0.0
        self.last_period_error_s = 0.0
        self.sections.clear()

    def now_ns(self) -> int:
        return time.perf_counter_ns()

    def wait_next(self) -> bool:
        """Block until the next deadline; return True if it had already been missed."""
        now = time.perf_counter_ns()
        if self._deadline_ns is None:
            self._deadline_ns = now + self.period_ns
            self._last_start_ns = now
            return False
        deadline = self._deadline_ns
        missed = now > deadline
        if missed:
            late_ns = now - deadline
            self.late += 1
            self.late_by_max_s = max(self.late_by_max_s, late_ns / 1e9)
            if late_ns > self.period_ns:
                # Re-anchor rather than burst: the next tick is a full period from now.
                self.overruns += 1
                deadline = now
        else:
            sleep_ns = deadline - now - self.spin_ns
            if sleep_ns > 0:
                time.sleep(sleep_ns / 1e9)
            while time.perf_counter_ns() < deadline:
                pass
        start = time.perf_counter_ns()
        if not missed:
            self.late_by_max_s = max(self.late_by_max_s, (start - deadline) / 1e9)
        assert self._last_start_ns is not None
        self.last_period_s = (start - self._last_start_ns) / 1e9
        self.last_period_error_s = self.last_period_s - self.period_s
        self._last_start_ns = start
        self._deadline_ns = deadline + self.period_ns
        self.ticks += 1
        return missed

    @contextmanager
    def section(self, name: str) -> Iterator[SectionStats]:
        """Time a part of the tick: ``with pacer.section("logging"): ...``."""
        stats = self.sections.setdefault(name, SectionStats())
        t0 = time.perf_counter_ns()
        try:
            yield stats
        finally:
            dt = (time.perf_counter_ns() - t0) / 1e9
            stats.count += 1
            stats.total_s += dt
            stats.last_s = dt
            stats.max_s = max(stats.max_s, dt)

    def report(self) -> dict[str, object]:
        """Counters as a JSON-able dict (for exit summaries)."""
        return {
            "rate_hz": self.rate_hz,
            "ticks": self.ticks,
            "late": self.late,
            "overruns": self.overruns,
            "late_by_max_ms": self.late_by_max_s * 1e3,
            "sections_ms": {k: {"mean": v.mean_s * 1e3, "max": v.max_s * 1e3, "count": v.count}
                            for k, v in self.sections.items()},
        }
