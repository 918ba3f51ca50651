"""A SIGKILLed daemon's .rrd, read back with Rerun's own readers; a full disk stops only the recording."""

import dataclasses
import subprocess
import warnings

import pytest

from robot_side.config import LogConfig
from robot_side.daemon import run_daemon
from tools.bench.faults import recording_kill, rerun_cli, ticks_covered
from tools.logs.reader import RrdLog, mid_message_cut, repair_rrd


def test_killed_daemons_rrd_is_read_by_rerun_up_to_within_1_5_s_of_the_kill():
    r = recording_kill(runs=1, seconds_before=2.0)
    run = r["runs"][0]
    print(run)
    assert run["rerun_merge_rc"] == 0  # Rerun's own decoder takes the file as the kill left it
    assert run["complete_to_tick"] > 50
    assert run["lost_before_kill_ms"] < 1500.0


def test_a_partly_written_last_message(tmp_path, daemon_config):
    rrd = tmp_path / "s.rrd"
    run_daemon(daemon_config, seconds=1.0, record_path=rrd)
    whole = ticks_covered(rrd)
    cut = tmp_path / "cut.rrd"
    data = rrd.read_bytes()
    cut.write_bytes(data[: mid_message_cut(data, len(data) - 3000)])  # a kill in the middle of writing a message
    # Rerun's Python reader refuses the whole file ...
    with pytest.raises(RuntimeError, match="exceeds file size"):
        ticks_covered(cut)
    # ... Rerun's stream decoder (the viewer's, `rerun rrd merge`) keeps every whole message ...
    merged = tmp_path / "merged.rrd"
    assert subprocess.run([rerun_cli(), "rrd", "merge", str(cut), "-o", str(merged)],
                          capture_output=True, timeout=60).returncode == 0
    kept = ticks_covered(merged)
    assert kept and all(0 < kept[e] <= whole[e] for e in kept)
    # ... and so does the project's reader, which can write a copy RrdReader takes.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert len(RrdLog.load(cut).series("robot/timing")) > 10
    repaired = tmp_path / "repaired.rrd"
    assert repair_rrd(cut, repaired).damaged
    assert ticks_covered(repaired)


def test_low_disk_stops_the_recording_not_the_robot(tmp_path, daemon_config):
    from robot_side.recording.disk_space import free_mb

    free = free_mb(tmp_path)
    # The disk "fills" once it is checked: a floor just above what is free now.
    config = dataclasses.replace(daemon_config, log=LogConfig(min_free_disk_mb=free + 1e6, warn_free_disk_mb=free + 2e6))
    rrd = tmp_path / "full.rrd"
    s = run_daemon(config, seconds=1.0, record_path=rrd)
    assert s.ticks == 50 and s.failure is None and s.exit_code == 0
    assert s.recording_stopped is not None and "min_free_disk_mb" in s.recording_stopped
    assert not rrd.exists()  # checked before it started: nothing half-written


def test_disk_filling_while_recording_stops_it_cleanly(tmp_path, daemon_config, monkeypatch):
    import robot_side.recording.disk_space as disk_space

    real = disk_space.free_mb
    calls = []

    def filling(path):
        calls.append(path)
        return real(path) if len(calls) == 1 else 0.0  # room at start, none a moment later

    monkeypatch.setattr(disk_space, "free_mb", filling)
    config = dataclasses.replace(daemon_config, log=dataclasses.replace(daemon_config.log, min_free_disk_mb=1.0))
    rrd = tmp_path / "filling.rrd"
    s = run_daemon(config, seconds=3.0, record_path=rrd)
    assert s.ticks == 150 and s.failure is None  # the robot loop went on
    assert s.recording_stopped is not None and "0 MB free" in s.recording_stopped
    frames = len(RrdLog.load(rrd).series("robot/timing"))
    assert 0 < frames < 150  # what was recorded before the stop is kept, closed properly
