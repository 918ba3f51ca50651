"""Network faults with real processes: a hung teleop, a stalled link, a restarted daemon, a
teleop that starts first. Every part is an `mrmc` process or a Zenoh session on loopback;
what the robot did is read from its state broadcast (tools.bench.fault_rig)."""

import signal
import time

import pytest

from tools.bench.faults import PROMISE_MS, fuzz, link_stall, teacher_loss
from tools.bench.fault_rig import StateWatcher, intervening_for, start_daemon, start_teleop
from tools.ops.scripted_session import free_tcp_port


def test_killed_or_hung_teleop_means_zero_correction_within_100_ms_then_resumes():
    r = teacher_loss(runs=2, endpoint="standin")  # SIGKILL, then SIGSTOP + SIGCONT
    print(r["runs"])
    assert [run["signal"] for run in r["runs"]] == ["SIGKILL", "SIGSTOP"]
    for run in r["runs"]:
        assert run["zero_after_ms"] is not None and run["zero_after_ms"] < PROMISE_MS, run
        assert run["stays_zero"], run
    # After SIGCONT the same teleop's corrections are applied again; nobody restarted.
    assert r["runs"][1]["resumed"] and r["runs"][1]["resumed_after_s"] < 5.0
    assert r["daemon_exit_code"] == 0


def test_stalled_link_backlog_is_never_applied():
    r = link_stall(stall_s=2.0, endpoint="standin", before_s=0.5, after_s=1.0)
    print({k: r[k] for k in ("backlog_samples", "backlog_applied", "applied_age_ms", "daemon_rejected_by_reason", "daemon_intake")})
    assert r["backlog_applied"] == 0
    if r["daemon_overruns"] or r["daemon_exit_code"] != 0:
        # The promise holds while the loop keeps its rate; a machine starved this much breaks that
        # precondition (the daemon fails safe, exit code 6), so the timing below says nothing.
        pytest.skip(f"the machine was too loaded: daemon overruns {r['daemon_overruns']}, rc {r['daemon_exit_code']}")
    assert r["backlog_samples"] > 1500  # ~1.9 s of a 1 kHz stream was held up
    # Every correction the robot was seen applying was younger than the promise when seen.
    assert r["applied_ticks"] > 20 and r["applied_age_ms"]["max"] < PROMISE_MS
    assert r["intervening_during_stall"] == 0 and r["states_during_stall"] > 50
    # Every held-up sample is accounted for: refused as late when decoded, dropped unread past the
    # per-tick drain limit (overflow), or never delivered (the sender's queue drops under back-pressure:
    # sequence gaps). How the backlog splits depends on how much of it the sender's queue kept and how
    # fast the relay releases it, which the machine's load decides: on this host 135 late in a CI run
    # under the whole suite, 391-392 quiet and 727-903 with both cores busy (`mrmc bench faults
    # --scenario link-stall`), the rest lost or overflowed. So the split is not asserted, only that
    # part of the backlog reached the daemon and was refused as late.
    intake = r["daemon_intake"]
    late = r["daemon_rejected_by_reason"].get("late", 0)
    assert late > 0
    assert late + intake["overflow"] + intake["gaps"] >= r["backlog_samples"]
    assert r["resumed_after_ms"] is not None and r["resumed_after_ms"] < 1000.0  # fresh samples resume it


def test_hostile_messages_are_all_rejected_and_the_rate_holds():
    r = fuzz(messages=5000, endpoint="standin")
    assert r["daemon_accepted"] == 0 and r["intervening_ticks"] == 0 and r["states_intervening"] == 0
    if r["daemon_exit_code"] == 6:
        pytest.skip(f"the machine was too loaded: the daemon failed safe on overruns ({r['overruns']})")
    assert r["daemon_exit_code"] == 0 and not r["daemon_crashed"]
    # What the intake's ring held between ticks arrived (a loaded machine's late ticks let the
    # ring drop the oldest); every message that arrived was rejected by a reason, none applied.
    assert 0 < r["daemon_arrived"] <= r["sent"] == 5000
    assert r["daemon_accepted"] == 0 and r["intervening_ticks"] == 0 and r["states_intervening"] == 0
    assert sum(r["daemon_rejected_by_reason"].values()) == r["daemon_arrived"] - r["daemon_overflow"]
    assert r["overrun_beyond_2_periods"] is False


def test_daemon_restarted_under_a_running_teleop():
    port = free_tcp_port()
    teleop = start_teleop(port)
    try:
        for attempt in range(2):  # the first daemon, then its replacement
            daemon = start_daemon(port)
            try:
                with StateWatcher(port) as watcher:
                    assert watcher.wait(lambda st: intervening_for(st, 10), timeout_s=40.0), \
                        f"daemon {attempt}: the running teleop's corrections never arrived"
            finally:
                rc, _, err = daemon.stop(signal.SIGKILL if attempt == 0 else signal.SIGINT)
            assert attempt == 0 or rc == 0, err[-2000:]
        assert teleop.proc.poll() is None  # the same teleop process throughout
    finally:
        rc, out, _ = teleop.stop()
    counters = teleop.json_summary(out)
    assert rc == 0 and counters is not None and counters["sent"] > 1000


def test_teleop_started_before_the_daemon():
    port = free_tcp_port()
    teleop = start_teleop(port, extra=["--wait-robot-s", "60"])  # it is told to wait for the robot
    try:
        time.sleep(2.0)  # nobody listens yet: teleop keeps trying
        assert teleop.proc.poll() is None
        daemon = start_daemon(port)
        try:
            with StateWatcher(port) as watcher:
                assert watcher.wait(lambda st: intervening_for(st, 10), timeout_s=40.0)
        finally:
            rc, _, err = daemon.stop()
        assert rc == 0, err[-2000:]
    finally:
        teleop.stop()
