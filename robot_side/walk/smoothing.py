"""Running-mean smoothing of the robot's sensors (thesis 4.3: running mean, window 5).

The thesis replaces the *middle* point of the window; a 50 Hz controller cannot wait for
future samples, so this is the causal (trailing) form: the mean of the newest ``window``
readings. At 50 Hz a window of 5 spans 0.1 s, the thesis's detection bound.
"""

from __future__ import annotations

import numpy as np

# The thesis's window (4.3): five readings, 0.1 s at 50 Hz. Every walk caller smooths with it.
SMOOTHING_WINDOW = 5


class RunningMean:
    """Trailing running mean over the last ``window`` vectors of width ``width``."""

    def __init__(self, width: int, *, window: int = SMOOTHING_WINDOW) -> None:
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        if width < 1:
            raise ValueError(f"width must be >= 1, got {width}")
        self.window = int(window)
        self.width = int(width)
        self._buf = np.zeros((self.window, self.width))
        self._sum = np.zeros(self.width)
        self._count = 0
        self._next = 0

    @property
    def filled(self) -> int:
        """How many readings the mean currently covers (< window during warm-up)."""
        return min(self._count, self.window)

    def reset(self) -> None:
        self._buf[:] = 0.0
        self._sum[:] = 0.0
        self._count = 0
        self._next = 0

    def update(self, reading: np.ndarray) -> np.ndarray:
        """Add one reading and return the mean of the newest ``window`` (a new array)."""
        x = np.asarray(reading, dtype=float)
        if x.shape != (self.width,):
            raise ValueError(f"reading has shape {x.shape}, expected ({self.width},)")
        if self._count >= self.window:
            self._sum -= self._buf[self._next]
        self._buf[self._next] = x
        self._sum += x
        self._next = (self._next + 1) % self.window
        self._count += 1
        # Recompute from the buffer now and then so float drift in the running sum never grows.
        if self._next == 0:
            self._sum = self._buf.sum(axis=0)
        return self._sum / self.filled
