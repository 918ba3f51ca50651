"""Under LoLA the bridge owns safety: a stopped or killed daemon, a killed bridge.

Real processes (`mrmc robot --endpoint lola://...` and its bridge) against the simulated Nao on a
LoLA socket in this process; what the robot was told is read from the commands the simulated
LoLA received, frame by frame.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from robot_side.endpoints.lola.messages import body_to_lola
from robot_side.safety.limits import safe_posture
from tests.conftest import free_tcp_port

REPO = Path(__file__).resolve().parents[4]


def _start_daemon(socket_path: Path, wait_for_robot_states) -> subprocess.Popen:
    zport = free_tcp_port()
    daemon = subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "robot", "--endpoint", f"lola://{socket_path}",
         "--listen", f"tcp/127.0.0.1:{zport}", "--seconds", "60", "--json"],
        cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert wait_for_robot_states(daemon, f"tcp/127.0.0.1:{zport}", 50, timeout_s=40) >= 50, "the daemon never ticked"
    return daemon


def _bridge_pid(daemon_pid: int) -> int:
    children = Path(f"/proc/{daemon_pid}/task/{daemon_pid}/children").read_text().split()
    for pid in children:
        if "robot_side.endpoints.lola.bridge" in Path(f"/proc/{pid}/cmdline").read_text():
            return int(pid)
    raise AssertionError(f"no LoLA bridge among the daemon's children {children}")


def _ramp_start_ms(server, t_signal_ns: int) -> tuple[float, np.ndarray, np.ndarray]:
    """When the bridge began its ramp, from the commands LoLA received: the ramp is the first frame
    after the signal from which the farthest joint's distance to the crouch falls by exactly one
    frame's step at the rest speed (1 rad/s x 12 ms), five frames in a row; the walk's own motion
    never does that. Returns (ms after the signal, positions, stiffnesses) from the signal on."""
    t = np.asarray(server.records["t_send_ns"])
    pos = np.asarray(server.records["position"])
    stiff = np.asarray(server.records["stiffness"])
    after = np.nonzero(t > t_signal_ns)[0]
    d = np.max(np.abs(pos - body_to_lola(safe_posture())), axis=1)
    fall = d[:-1] - d[1:]  # fall[i]: from frame i to i + 1
    step = 1.0 * 0.012
    ramp = next(i + 1 for i in range(after[0] - 1, len(fall) - 5) if np.allclose(fall[i:i + 5], step, atol=1e-5))
    return (t[ramp] - t_signal_ns) / 1e6, pos[after], stiff[after]


def _check_rested(pos: np.ndarray, stiff: np.ndarray) -> None:
    goal = body_to_lola(safe_posture())
    assert np.max(np.abs(pos[-1] - goal)) < 0.01, "the robot did not reach the safe posture"
    assert stiff[0].max() > 0.9 and stiff[-1].max() == 0.0, "the stiffness was not lowered to zero"
    # Stiffness comes down only once the crouch is reached (never limp while standing).
    first_low = np.nonzero(stiff.max(axis=1) < stiff[0].max() - 1e-6)[0][0]
    assert np.max(np.abs(pos[first_low] - goal)) < 0.01


def test_a_stopped_daemon_is_rested_by_the_bridge_and_exits_7_on_resume(lola_socket_path, wait_for_robot_states):
    from sim_bridge.servers.lola import LolaSimServer

    with LolaSimServer(socket_path=str(lola_socket_path)) as server:
        daemon = _start_daemon(lola_socket_path, wait_for_robot_states)
        try:
            t_stop = time.monotonic_ns()
            os.kill(daemon.pid, signal.SIGSTOP)
            time.sleep(2.5)
            ramp_ms, pos, stiff = _ramp_start_ms(server, t_stop)
            os.kill(daemon.pid, signal.SIGCONT)
            out, err = daemon.communicate(timeout=30)
        finally:
            if daemon.poll() is None:
                os.kill(daemon.pid, signal.SIGCONT)
                daemon.kill()
                daemon.communicate()
        assert server.missed_answers == 0 and server.wrong_maps == 0
    # The last target came at most one tick (20 ms) before the stop: within 150 ms of it.
    assert ramp_ms + 20.0 < 150.0, f"the ramp began {ramp_ms:.0f} ms after SIGSTOP"
    _check_rested(pos, stiff)
    assert daemon.returncode == 7, err[-2000:]
    summary = json.loads(out)
    assert summary["failure"]["kind"] == "stalled" and "bridge rested the robot" in summary["failure"]["detail"]


def test_a_killed_daemon_is_rested_by_the_bridge_which_then_leaves(lola_socket_path, wait_for_robot_states):
    from sim_bridge.servers.lola import LolaSimServer

    with LolaSimServer(socket_path=str(lola_socket_path)) as server:
        daemon = _start_daemon(lola_socket_path, wait_for_robot_states)
        t_kill = time.monotonic_ns()
        daemon.kill()
        daemon.communicate()
        time.sleep(2.5)
        ramp_ms, pos, stiff = _ramp_start_ms(server, t_kill)
        closed = server.clients_closed
    assert ramp_ms + 20.0 < 150.0, f"the ramp began {ramp_ms:.0f} ms after SIGKILL"
    _check_rested(pos, stiff)
    assert closed == 1, "the bridge should close the socket once the robot rests and its daemon is gone"


def test_a_killed_bridge_closes_the_socket_and_the_daemon_exits_lost(lola_socket_path, wait_for_robot_states):
    from sim_bridge.servers.lola import LolaSimServer

    with LolaSimServer(socket_path=str(lola_socket_path)) as server:
        daemon = _start_daemon(lola_socket_path, wait_for_robot_states)
        try:
            os.kill(_bridge_pid(daemon.pid), signal.SIGKILL)
            out, err = daemon.communicate(timeout=30)
        finally:
            if daemon.poll() is None:
                daemon.kill()
                daemon.communicate()
        time.sleep(0.1)
        closed = server.clients_closed
    assert closed == 1
    assert daemon.returncode == 3, err[-2000:]
    assert json.loads(out)["failure"]["kind"] == "endpoint_lost"
