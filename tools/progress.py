"""One progress bar for every long command, drawn by tqdm on stderr: ``stage  42%|###  | 42/100 [00:10<00:14]``.

On a terminal tqdm rewrites the line in place (at most five times a second); on a pipe or a
log file the bar is written as whole lines, about one per tenth of the work, so a CI log shows
progress without thousands of updates. Use it as a context manager so the line is always ended.
"""

from __future__ import annotations

import sys
from typing import Any

from tqdm import tqdm

REDRAW_S = 0.2


class _Lines:
    """A pipe or log file gets whole lines: each of tqdm's in-place redraws becomes one line."""

    def __init__(self, stream: Any) -> None:
        self.stream = stream

    def write(self, text: str) -> None:
        line = text.replace("\r", "").rstrip("\n")
        if line.strip():
            self.stream.write(line + "\n")

    def flush(self) -> None:
        self.stream.flush()


def progress(total: int, stage: str, *, stream: Any = None) -> tqdm:
    """A bar counting ``update()`` calls up to ``total`` under the label ``stage``."""
    stream = stream or sys.stderr
    total = max(1, int(total))
    if bool(getattr(stream, "isatty", lambda: False)()):
        return tqdm(total=total, desc=f"{stage:<14}", file=stream, dynamic_ncols=True, mininterval=REDRAW_S,
                    unit="run")
    # maxinterval: tqdm's monitor thread would otherwise drop to a line per update after a slow tenth.
    return tqdm(total=total, desc=f"{stage:<14}", file=_Lines(stream), ascii=True, ncols=80, mininterval=0.0,
                miniters=max(1, total // 10), maxinterval=float("inf"), unit="run")
