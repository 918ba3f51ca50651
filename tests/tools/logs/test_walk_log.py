"""tools.logs.walk_log: a real daemon .rrd into per-tick arrays; truncated and damaged files recover."""

import dataclasses
import logging

import numpy as np
import pytest

from robot_side.walk.cycle import MODEL_SENSOR_NAMES
from tools.logs.reader import NotAnRrdError, RrdLog, message_spans, mid_message_cut
from tools.logs.walk_log import (
    WalkLogError,
    WalkSessionLog,
    concat,
    load_npz,
    read_walk_log,
    save_npz,
    write_walk_rrd,
)

V = (0.03, -0.02, 0.01, 0.0)  # the last channel 0: zero is a value, not "no correction"


@pytest.fixture(scope="module")
def session_rrd(tmp_path_factory, taught_session):
    rrd = tmp_path_factory.mktemp("walk_log") / "session.rrd"
    # V with the deadman held for 0.6 s, then silence. Without the 3D body: its static URDF
    # (~155 kB) would fill the first third of this 2 s file, where the truncation test cuts.
    summary = taught_session(rrd, bursts_s=(0.6,), values=lambda seq: V, body=False)
    return rrd, summary


def test_reads_every_tick_with_no_correction_apart_from_zero(session_rrd, caplog):
    rrd, summary = session_rrd
    with caplog.at_level(logging.WARNING):
        log = read_walk_log(rrd)
    assert not caplog.records  # an intact file reads without a warning
    raw = RrdLog.load(rrd)
    assert len(log) == summary.ticks == 100
    assert log.tick.tolist() == list(range(100))
    assert log.space == "joint" and log.source == str(rrd)
    assert log.sensors_raw.shape == log.sensors_smoothed.shape == (100, len(MODEL_SENSOR_NAMES))
    assert np.array_equal(log.sensors_smoothed, raw.series("robot/sensors/smoothed").values)
    assert log.time_s[0] == 0.0 and log.duration_s == pytest.approx(1.98, abs=0.1)
    assert np.all(np.diff(log.time_s) > 0)
    # Corrections: NaN rows where none was received, the exact values (incl. the zero) where one was.
    has = log.has_correction
    assert 10 <= has.sum() < 100
    assert np.isnan(log.received[~has]).all()
    assert np.allclose(log.received[has], V)
    assert (log.received[has, 3] == 0.0).all()
    assert log.intervening.sum() == summary.intervening_ticks
    assert np.allclose(log.applied[log.intervening], V) and np.all(log.applied[~log.intervening] == 0)
    assert np.isnan(log.sample_age_ms[0]) and np.nanmax(log.sample_age_ms) > 100  # silent at the end
    assert log.counters[-1, 0] == summary.intake["accepted"]
    # The sensor model the daemon logged, recovered from the band entities.
    band = raw.series("robot/sensors/band/AngleX").values
    assert np.allclose(log.model_mean[:, MODEL_SENSOR_NAMES.index("AngleX")], band[:, 1])
    assert np.isnan(log.model_mean[:, MODEL_SENSOR_NAMES.index("GyroscopeX")]).all()
    counts = log.acc_counts()
    assert counts.shape == (100, 2) and counts.dtype.kind == "i"
    assert np.all(np.abs(counts) <= 128)


def test_truncated_file_yields_the_intact_frames_with_a_warning(session_rrd, tmp_path, caplog):
    rrd, _ = session_rrd
    data = rrd.read_bytes()
    full = read_walk_log(rrd)
    seen = []
    # From half way: the file starts with the viewer's layout (the blueprint, ~115 kB), no frames.
    for frac in (0.5, 0.7, 0.9, 0.999):
        cut = tmp_path / f"cut_{frac}.rrd"
        cut.write_bytes(data[: mid_message_cut(data, int(len(data) * frac))])
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="tools.logs.walk_log"):
            part = read_walk_log(cut)
        assert any(r.getMessage().startswith(f"{cut}: truncated recording (") and " kept " in r.getMessage()
                   for r in caplog.records)
        assert 0 < len(part) <= len(full)
        # Every recovered frame is exactly the one of the complete file.
        idx = np.searchsorted(full.tick, part.tick)
        assert np.array_equal(full.tick[idx], part.tick)
        assert np.array_equal(full.sensors_smoothed[idx], part.sensors_smoothed)
        assert np.array_equal(np.isnan(full.received[idx]), np.isnan(part.received))
        seen.append(len(part))
    assert seen == sorted(seen) and seen[0] < seen[-1]  # more file, more frames
    # Cut inside the file header or before any frame: a clear error, not a crash.
    head = tmp_path / "head.rrd"
    head.write_bytes(data[:200])
    with pytest.raises((NotAnRrdError, WalkLogError), match=str(head)):
        read_walk_log(head)


def _arrow_messages(data):
    """(start, end) of the Arrow payloads (message kind 2) of an intact .rrd."""
    return [(start, end) for kind, start, end in message_spans(data) if kind == 2]


def test_flipped_bytes_lose_only_the_damaged_messages(session_rrd, tmp_path, caplog):
    rrd, _ = session_rrd
    data = rrd.read_bytes()
    full = read_walk_log(rrd)
    arrow = _arrow_messages(data)
    assert len(arrow) > 20
    # Damage every 4th message of the middle half: frames of the robot's entities are lost for sure.
    damaged = bytearray(data)
    for start, end in arrow[len(arrow) // 4: 3 * len(arrow) // 4: 4]:
        mid = (start + end) // 2
        damaged[mid:mid + 6] = bytes(b ^ 0xFF for b in damaged[mid:mid + 6])
    path = tmp_path / "flipped.rrd"
    path.write_bytes(bytes(damaged))
    with caplog.at_level(logging.WARNING, logger="tools.logs.walk_log"):
        part = read_walk_log(path)
    warnings = [r.getMessage() for r in caplog.records if str(path) in r.getMessage()]
    assert warnings and "damaged recording (" in warnings[0] and "messages dropped" in warnings[0] and " kept " in warnings[0]
    assert 0 < len(part) < len(full)
    idx = np.searchsorted(full.tick, part.tick)
    assert np.array_equal(full.tick[idx], part.tick)
    for name in ("sensors_raw", "sensors_smoothed", "applied", "intervening", "phase"):
        assert np.array_equal(getattr(full, name)[idx], getattr(part, name)), name
    assert np.array_equal(full.received[idx], part.received, equal_nan=True)
    # Single random flips anywhere: never a crash, never more frames than were written. (Not
    # "never a wrong value": an .rrd has no checksums, so a flip inside a payload that still
    # decodes yields wrong numbers no reader can detect; the session's bytes differ run to run,
    # and such a flip was seen here once.)
    rng = np.random.default_rng(7)
    for trial in range(3):
        one = bytearray(data)
        pos = int(rng.integers(len(data) // 4, len(data) * 3 // 4))
        one[pos:pos + 6] = bytes(b ^ 0xFF for b in one[pos:pos + 6])
        p = tmp_path / f"flip{trial}.rrd"
        p.write_bytes(bytes(one))
        got = read_walk_log(p)
        assert len(got) <= len(full)


def test_not_an_rrd_is_a_clear_error(tmp_path):
    junk = tmp_path / "notes.rrd"
    junk.write_text("this is a text file, not a recording\n")
    with pytest.raises(NotAnRrdError, match="not a Rerun .rrd"):
        read_walk_log(junk)
    with pytest.raises(FileNotFoundError):
        read_walk_log(tmp_path / "absent.rrd")


def _synthetic(n, source="synthetic", t0=0):
    rng = np.random.default_rng(n)
    received = np.full((n, 4), np.nan)
    received[n // 2:] = 0.01
    return WalkSessionLog(source=source, tick=np.arange(t0, t0 + n), time_s=np.arange(n) * 0.02,
                          phase=np.arange(n) % 52, sensors_raw=rng.normal(size=(n, 7)),
                          sensors_smoothed=rng.normal(size=(n, 7)), received=received,
                          intervening=~np.isnan(received[:, 0]), applied=np.nan_to_num(received))


def test_plain_constructor_concat_and_npz_round_trip(tmp_path):
    a, b = _synthetic(30, "a"), _synthetic(20, "b")
    assert np.isnan(a.period_ms).all() and a.fresh is None  # optional columns default to unknown
    both = concat([a, b])
    assert len(both) == 50 and both.source == "a + b"
    assert np.array_equal(both.received[30:], b.received, equal_nan=True)
    path = save_npz(both, tmp_path / "log.npz")
    back = load_npz(path)
    assert back.source == both.source and back.space == "joint"
    for name in ("tick", "time_s", "phase", "sensors_smoothed", "received", "intervening", "applied"):
        assert np.array_equal(getattr(back, name), getattr(both, name), equal_nan=True), name
    assert back.fresh is None
    with pytest.raises(WalkLogError, match="received has shape"):
        dataclasses.replace(a, received=np.zeros((29, 4)))
    with pytest.raises(WalkLogError, match="different correction spaces"):
        concat([a, dataclasses.replace(b, space="task")])
    assert len(a.slice(a.intervening)) == 15


def test_in_process_log_written_like_the_daemon_reads_back(tmp_path):
    lg = dataclasses.replace(_synthetic(80), space="task", period_ms=np.full(80, 20.0),
                             sample_age_ms=np.where(np.arange(80) >= 40, 1.5, np.nan))
    path = write_walk_rrd(lg, tmp_path / "episode.rrd")
    back = read_walk_log(path)
    assert back.space == "task" and len(back) == 80
    for name in ("tick", "phase", "sensors_raw", "sensors_smoothed", "received", "intervening", "applied",
                 "sample_age_ms", "period_ms"):
        assert np.allclose(getattr(back, name), getattr(lg, name), equal_nan=True), name
    assert np.allclose(back.time_s, lg.time_s)


@pytest.mark.filterwarnings("ignore:RRD file has no footer")  # neither copy has a footer; rerun says so
def test_repaired_copy_reads_with_rerun_itself(session_rrd, tmp_path):
    from rerun.chunk import RrdReader

    from tools.logs.reader import repair_rrd

    rrd, _ = session_rrd
    data = bytearray(rrd.read_bytes())
    arrow = _arrow_messages(bytes(data))
    start, end = arrow[len(arrow) // 2]
    data[(start + end) // 2:(start + end) // 2 + 6] = b"\xff" * 6
    damaged = tmp_path / "damaged.rrd"
    damaged.write_bytes(bytes(data[: mid_message_cut(bytes(data), int(len(data) * 0.8))]))
    with pytest.raises(RuntimeError):  # rerun alone gives up on the truncated file
        list(RrdReader(damaged).stream())
    recovery = repair_rrd(damaged, tmp_path / "repaired.rrd")
    assert recovery.damaged and recovery.messages_dropped <= 1
    chunks = list(RrdReader(tmp_path / "repaired.rrd").stream())
    assert len(chunks) > 10
    assert len(read_walk_log(tmp_path / "repaired.rrd")) == len(read_walk_log(damaged))
