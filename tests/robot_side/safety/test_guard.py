"""The guard beside a NAOqi daemon: real processes, `mrmc sim naoqi` over real libqi, real Zenoh.

The daemon (`mrmc robot --endpoint naoqi://...`) starts its guard; the test SIGKILLs or
SIGSTOPs the daemon and reads, from the simulated Nao, when ALMotion.rest() arrived.
"""

import importlib.util
import json
import os
import re
import signal
import time

import pytest


requires_qi = pytest.mark.skipif(importlib.util.find_spec("qi") is None, reason="qi (mrmc[naoqi]) is not installed")
REST_WITHIN_MS = 300.0


def _rest_arrival_ns(truth, timeout_s: float = 5.0) -> int | None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        times = truth.firstCallTimes()
        if "ALMotion.rest" in times:
            return int(times["ALMotion.rest"])
        time.sleep(0.01)
    return None


def _settled_count(truth, name: str, *, quiet_s: float = 0.3, timeout_s: float = 5.0) -> int:
    """The call count once it has not changed for ``quiet_s``."""
    deadline = time.monotonic() + timeout_s
    count = truth.callCounts().get(name, 0)
    while time.monotonic() < deadline:
        time.sleep(quiet_s)
        now = truth.callCounts().get(name, 0)
        if now == count:
            break
        count = now
    return count


@requires_qi
@pytest.mark.parametrize(("sig", "hand_guard"), [(signal.SIGKILL, False), (signal.SIGSTOP, False),
                                                 (signal.SIGSTOP, True)],
                         ids=["SIGKILL", "SIGSTOP", "SIGSTOP-hand-run-guard"])
def test_guard_rests_the_nao_within_300_ms_of_the_daemon_stopping(sig, hand_guard, naoqi_daemon):
    daemon, truth = naoqi_daemon(50, hand_guard=hand_guard)
    assert "ALMotion.rest" not in truth.firstCallTimes()
    t_signal_ns = time.monotonic_ns()
    os.kill(daemon.pid, sig)
    rest_ns = _rest_arrival_ns(truth)
    assert rest_ns is not None, "the guard never rested the robot"
    latency_ms = (rest_ns - t_signal_ns) / 1e6
    print(f"{signal.Signals(sig).name}: rest() arrived {latency_ms:.1f} ms after the signal")
    # Not before the 200 ms heartbeat timeout (counted from the last heartbeat, up to two
    # 20 ms periods before the signal), and within 300 ms of the signal.
    assert 160.0 <= latency_ms < REST_WITHIN_MS
    if sig == signal.SIGSTOP:
        # Resumed while the guard's rest() is still under way (it takes ~1.4 s here), the daemon
        # finds, before it commands anything, that the robot was rested (its own guard's
        # timeout passed, or, for a guard it does not know of, the guard's mark in ALMemory):
        # it ends, exit code 7, the summary says why, and not one joint command follows.
        time.sleep(0.3)
        # Commands the daemon sent before it was stopped may still be on their way to the robot
        # (on a starved machine the server answers late): count once they have all arrived.
        commands_before = _settled_count(truth, "ALMotion.setAngles")
        t_cont_ns = time.monotonic_ns()
        os.kill(daemon.pid, signal.SIGCONT)
        out, err = daemon.communicate(timeout=30)
        assert daemon.returncode == 7, err[-3000:]
        after = truth.callCounts()
        arrived = after.get("ALMotion.setAngles", 0) - commands_before
        summary = json.loads(out)
        detail = summary["failure"]["detail"]
        # The stall the daemon found spans the whole stop: the first command it was about to send
        # after the resume is the one it refused (had one gone out, the next gap would be a tick).
        stood_ms = float(re.search(r"stood still (\d+) ms", detail).group(1))
        stopped_ms = (t_cont_ns - t_signal_ns) / 1e6
        print(f"stopped {stopped_ms:.0f} ms, the daemon found a {stood_ms:.0f} ms stall; joint commands that "
              f"reached the robot after the resume: {arrived}, rest() calls: {after.get('ALMotion.rest', 0)}")
        assert stood_ms >= stopped_ms - 40.0, detail
        # None sent after the resume; at most the one libqi held when the process was stopped
        # (sent before the stop, delivered after it: seen only on a starved machine).
        assert arrived <= 1, err[-4000:]
        assert after.get("ALMotion.rest", 0) == 1  # the guard's: the daemon rests nothing again
        assert summary["failure"]["kind"] == "stalled" and summary["exit_code"] == 7
        assert summary["safe_posture"]["how"] == "none"
        if hand_guard:
            assert "rested by another" in detail
        assert "Traceback" not in err
