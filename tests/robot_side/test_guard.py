"""The guard beside a NAOqi daemon: real processes, `mrmc sim naoqi` over real libqi, real Zenoh.

The daemon (`mrmc robot --endpoint naoqi://...`) starts its guard; the test SIGKILLs or
SIGSTOPs the daemon and reads, from the simulated Nao, when ALMotion.rest() arrived.
"""

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import free_tcp_port

REPO = Path(__file__).resolve().parents[2]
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


@requires_qi
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSTOP], ids=["SIGKILL", "SIGSTOP"])
def test_guard_rests_the_nao_within_300_ms_of_the_daemon_stopping(sig, wait_for_robot_states):
    from sim_bridge.naoqi_server import connect_session, start_server_process, stop_server_process

    port, zport = free_tcp_port(), free_tcp_port()
    server = start_server_process(port)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    daemon = subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "robot", "--endpoint", f"naoqi://127.0.0.1:{port}",
         "--listen", f"tcp/127.0.0.1:{zport}", "--seconds", "60", "--json"],
        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    session = None
    try:
        assert wait_for_robot_states(daemon, f"tcp/127.0.0.1:{zport}", 50, timeout_s=40) >= 50, "never ticked"
        session = connect_session(f"tcp://127.0.0.1:{port}", services=("MrmcSimTruth",))
        truth = session.service("MrmcSimTruth")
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
            # Resumed, the daemon finds its loop stood still past the guard's timeout: it must
            # not drive the rested robot again. It ends, exit code 7, the summary says why.
            os.kill(daemon.pid, signal.SIGCONT)
            out, err = daemon.communicate(timeout=30)
            assert daemon.returncode == 7, err[-3000:]
            summary = json.loads(out)
            assert summary["failure"]["kind"] == "stalled" and summary["exit_code"] == 7
            assert summary["safe_posture"]["how"] == "rest"
            assert "Traceback" not in err
    finally:
        if session is not None:
            session.close()
        if daemon.poll() is None:
            os.kill(daemon.pid, signal.SIGCONT)
            daemon.kill()
        daemon.communicate()
        stop_server_process(server)
