"""Emergency STOP on a NAOqi robot: the daemon rests it with ALMotion.rest() once and commands
nothing after. Real libqi on loopback against `mrmc sim naoqi`, real `mrmc robot` and `mrmc stop`."""

import importlib.util
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[4]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _mrmc(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tools.cli", *args], cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.skipif(importlib.util.find_spec("qi") is None, reason="qi (mrmc[naoqi]) is not installed")
def test_stop_rests_a_naoqi_robot_and_commands_nothing_after(tmp_path, wait_for_robot_states):
    from sim_bridge.servers.naoqi import (
        connect_session,
        start_server_process,
        stop_server_process,
    )

    port, zport = _free_port(), _free_port()
    server = start_server_process(port)
    try:
        endpoint = f"tcp/127.0.0.1:{zport}"
        # This test is about the STOP, not the link: tolerate the missed reads of a loaded machine.
        cfg = tmp_path / "naoqi.toml"
        cfg.write_text(f'[endpoint]\nurl = "naoqi://127.0.0.1:{port}"\n[endpoint.options]\nmissed_ticks_allowed = 50\n')
        daemon = _mrmc("robot", "--config", str(cfg), "--listen", endpoint, "--seconds", "6", "--json")
        assert wait_for_robot_states(daemon, endpoint, 50) >= 50, daemon.stderr.read() if daemon.poll() else ""
        stop = _mrmc("stop", "--connect", endpoint, "--sender-id", "77", "--json")
        stop_out, _ = stop.communicate(timeout=30)
        time.sleep(1.0)
        session = connect_session(f"tcp://127.0.0.1:{port}", services=("MrmcSimTruth",))
        calls_while_running = session.service("MrmcSimTruth").callCounts()
        session.close()
        out, err = daemon.communicate(timeout=40)
    finally:
        stop_server_process(server)
    assert stop.returncode == 0 and json.loads(stop_out)["confirmed"]
    summary = json.loads(out)
    assert summary["stop"]["stopped"] and summary["stop"]["stopped_by"] == 77
    assert daemon.returncode == 0, err[-2000:]
    # Rested once by the STOP while the daemon still ran; no joint command after the stop tick.
    assert calls_while_running.get("ALMotion.rest", 0) == 1
    assert calls_while_running["ALMotion.setAngles"] <= summary["stop"]["stop_tick"] + 3
