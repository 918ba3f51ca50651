"""One progress bar for every long command: ``stage done/total [bar] elapsed, ETA`` on stderr.

On a terminal the line is rewritten in place (at most five times a second, and always at the
end); on a pipe or a log file it is written as whole lines, about one per tenth of the work,
so a CI log shows progress without thousands of lines.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

WIDTH = 24
REDRAW_S = 0.2


class Progress:
    """Counts ``step()`` calls up to ``total`` and reports them on ``stream`` (stderr)."""

    def __init__(self, total: int, stage: str, *, stream: Any = None) -> None:
        self.total, self.stage, self.done = max(1, int(total)), stage, 0
        self.t0 = time.monotonic()
        self.stream = stream or sys.stderr
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = 0.0
        self._draw()

    def _draw(self) -> None:
        now = time.monotonic()
        self._last = now
        elapsed = now - self.t0
        eta = elapsed / self.done * (self.total - self.done) if self.done else float("nan")
        filled = int(WIDTH * self.done / self.total)
        eta_txt = "--" if math.isnan(eta) else f"{eta:4.0f}s"
        line = (f"{self.stage:<14} {self.done:>5d}/{self.total:<5d} [{'#' * filled}{'.' * (WIDTH - filled)}]"
                f" {elapsed:5.0f}s elapsed, ETA {eta_txt}")
        finished = self.done >= self.total
        self.stream.write(("\r" + line + ("\n" if finished else "")) if self._tty else line + "\n")
        self.stream.flush()

    def step(self, n: int = 1) -> None:
        self.done += n
        if self.done >= self.total:
            self._draw()
        elif self._tty:
            if time.monotonic() - self._last >= REDRAW_S:
                self._draw()
        elif self.done % max(1, self.total // 10) < n:
            self._draw()
