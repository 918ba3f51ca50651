"""The one progress bar (tqdm): whole lines about once per tenth on a pipe, in place on a terminal."""

from __future__ import annotations

import io

from tools.progress import progress


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_on_a_pipe_it_writes_about_one_line_per_tenth_and_the_last():
    buf = io.StringIO()
    with progress(100, "stage", stream=buf) as bar:
        for _ in range(100):
            bar.update()
    text = buf.getvalue()
    lines = text.splitlines()
    assert "\r" not in text
    assert 10 <= len(lines) <= 13 and "100/100" in lines[-1] and lines[0].startswith("stage")
    assert [ln for ln in lines if "50/100" in ln]  # the middle of the work was reported


def test_on_a_terminal_it_rewrites_one_line_and_ends_it():
    term = _Terminal()
    with progress(5, "stage", stream=term) as bar:
        for _ in range(5):
            bar.update()
    out = term.getvalue()
    assert out.startswith("\r") and out.count("\n") == 1 and out.endswith("\n") and "5/5" in out
