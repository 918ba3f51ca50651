"""Percentile summaries of timings, the shape every summary and benchmark reports."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np


def percentiles(values: Iterable[float] | np.ndarray) -> dict[str, float | None]:
    """``{"p50", "p99", "max"}`` over the finite values; all None when there are none."""
    a = np.asarray(list(values) if not isinstance(values, np.ndarray) else values, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {"p50": None, "p99": None, "max": None}
    p50, p99 = np.percentile(a, (50, 99))
    return {"p50": float(p50), "p99": float(p99), "max": float(a.max())}


class TimingRing:
    """The newest ``capacity`` rows of ``width`` timings (a ring: memory fixed however long the run)."""

    def __init__(self, capacity: int, width: int) -> None:
        if capacity < 1 or width < 1:
            raise ValueError("capacity and width must be >= 1")
        self._rows = np.full((int(capacity), int(width)), np.nan)
        self._next = 0
        self.count = 0

    def append(self, row: tuple[float, ...]) -> None:
        self._rows[self._next] = row
        self._next = (self._next + 1) % self._rows.shape[0]
        self.count += 1

    def values(self) -> np.ndarray:
        """(n, width), oldest first, n = min(count, capacity)."""
        if self.count < self._rows.shape[0]:
            return self._rows[: self.count].copy()
        return np.vstack([self._rows[self._next:], self._rows[: self._next]])
