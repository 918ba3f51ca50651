"""The one progress bar: whole lines about once per tenth on a pipe, in-place on a terminal."""

from __future__ import annotations

import io

from tools.progress import Progress


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_on_a_pipe_it_writes_about_one_line_per_tenth_and_the_last():
    buf = io.StringIO()
    bar = Progress(100, "stage", stream=buf)
    for _ in range(100):
        bar.step()
    lines = buf.getvalue().splitlines()
    assert "\r" not in buf.getvalue()
    assert 10 <= len(lines) <= 12 and "100/100" in lines[-1] and "ETA" in lines[-1]


def test_on_a_terminal_it_rewrites_one_line_and_ends_it():
    term = _Terminal()
    bar = Progress(5, "stage", stream=term)
    for _ in range(5):
        bar.step()
    out = term.getvalue()
    assert out.startswith("\r") and out.count("\n") == 1 and out.endswith("\n") and "5/5" in out
