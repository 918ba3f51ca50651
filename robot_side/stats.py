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
