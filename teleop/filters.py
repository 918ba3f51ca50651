"""Signal filters shared by the conditioning and the orientation devices."""

from __future__ import annotations

import math


class LowPass:
    """First-order low-pass filter with cutoff ``cutoff_hz``, timed by the samples' own clock.

    The gain comes from the real interval between samples (alpha = 1 - exp(-2 pi fc dt)), so
    the response is the same whether the loop runs at its nominal rate or late.
    """

    def __init__(self, cutoff_hz: float) -> None:
        if not (cutoff_hz > 0 and math.isfinite(cutoff_hz)):
            raise ValueError(f"cutoff_hz must be > 0, got {cutoff_hz}")
        self.cutoff_hz = float(cutoff_hz)
        self._y: float | None = None
        self._t_ns: int | None = None

    def reset(self) -> None:
        self._y = None
        self._t_ns = None

    @property
    def value(self) -> float | None:
        return self._y

    def update(self, x: float, t_mono_ns: int) -> float:
        if self._y is None or self._t_ns is None:
            # The first sample initialises the state: no slow start from zero.
            self._y, self._t_ns = float(x), t_mono_ns
            return self._y
        dt_s = max(0, t_mono_ns - self._t_ns) * 1e-9
        self._t_ns = t_mono_ns
        alpha = 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * dt_s)
        self._y += alpha * (float(x) - self._y)
        return self._y
