"""tools.logs.reader against the pinned rerun-sdk (0.41): what Rerun's own readers recover from damaged
copies of a real session, and that this project's reader recovers more (why its framing walker stays)."""

from __future__ import annotations

import importlib.util

import pytest
import rerun

from tools.bench.reader import (
    damaged_copies,
    ticks_catalog,
    ticks_mrmc,
    ticks_mrmc_rows,
    ticks_rrd_reader,
)


@pytest.fixture(scope="module")
def copies(tmp_path_factory, taught_session):
    d = tmp_path_factory.mktemp("reader")
    rrd = d / "session.rrd"
    # Without the 3D body: its static URDF (~155 kB) would fill the start of this short file,
    # where the 70 % cut is meant to fall among tick rows.
    taught_session(rrd, bursts_s=(0.6,), values=lambda seq: (0.02, -0.01, 0.0, 0.01), body=False)
    return damaged_copies(rrd, d, (0.7,))


def test_the_pinned_rerun_version():
    assert rerun.__version__.startswith("0.41."), rerun.__version__


def test_rrd_reader_suffices_for_an_intact_file_only(copies):
    assert ticks_rrd_reader(copies["intact"]) == (100, None)
    assert ticks_mrmc(copies["intact"]) == (100, None)
    ticks, error = ticks_rrd_reader(copies["cut_0.7"])
    assert ticks == 0 and error  # a truncated file yields nothing
    mine, _ = ticks_mrmc(copies["cut_0.7"])
    # The frames before the cut survive: 40-ish of 100, as this 2 s file opens with ~115 kB of the
    # viewer's layout (the blueprint) and the static series names before its first tick rows.
    assert 25 <= mine < 100
    ticks, error = ticks_rrd_reader(copies["flipped"])
    assert error and ticks < 100
    mine, _ = ticks_mrmc(copies["flipped"])
    assert ticks < mine < 100


@pytest.mark.skipif(importlib.util.find_spec("datafusion") is None,
                    reason="Rerun's catalog reader needs datafusion (pip install datafusion)")
def test_the_catalog_reader_recovers_a_truncation_but_not_a_damaged_payload(copies):
    assert ticks_catalog(copies["intact"]) == (100, None)
    ticks, error = ticks_catalog(copies["cut_0.7"])
    assert error is None and ticks == ticks_mrmc_rows(copies["cut_0.7"])[0] < 100  # the same rows as ours
    ticks, error = ticks_catalog(copies["flipped"])
    assert ticks == 0 and error


def test_rrd_reader_takes_a_cut_in_a_message_header_for_a_clean_end(copies, tmp_path):
    """Why the damaged copies cut inside a payload (tools.logs.reader.mid_message_cut): a cut in the
    16-byte header before a payload reads as an intact, shorter file; one byte into the payload fails."""
    from tools.logs.reader import message_spans, mid_message_cut

    data = copies["intact"].read_bytes()
    # A message 70 % into the file, among the tick rows (the file opens with the viewer's layout).
    _kind, start, end = next(m for m in message_spans(data) if m[1] > 0.7 * len(data))
    in_header, in_payload = tmp_path / "in_header.rrd", tmp_path / "in_payload.rrd"
    in_header.write_bytes(data[: start - 8])
    in_payload.write_bytes(data[: start + 1])
    ticks, error = ticks_rrd_reader(in_header)
    assert error is None and 0 < ticks < 100
    ticks, error = ticks_rrd_reader(in_payload)
    assert ticks == 0 and "exceeds file size" in error
    assert mid_message_cut(data, start - 8) == (start + end + 1) // 2
    assert mid_message_cut(data, start + 1) == start + 1
