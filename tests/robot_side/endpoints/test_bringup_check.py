"""`mrmc robot check` against both simulated robots, and against a simulated robot that lies."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

from robot_side.endpoints.bringup_check import EXIT_SURPRISE, run_check
from robot_side.endpoints.table import create_endpoint

REPO = Path(__file__).resolve().parents[3]


def _check_lola(socket_path: Path, capsys, **lies) -> tuple[int, str, object]:
    from sim_bridge.servers.lola import LolaSimServer

    with LolaSimServer(socket_path=str(socket_path), **lies) as server:
        url = f"lola://{socket_path}"
        rc = run_check(create_endpoint(url), url=url, yes=True)
        stiffness = server.stiffness_body.copy()
    return rc, capsys.readouterr().out, stiffness


def test_the_check_passes_every_step_under_lola(lola_socket_path, capsys):
    rc, out, stiffness = _check_lola(lola_socket_path, capsys)
    assert rc == 0, out
    assert "[7/7] rest" in out and "mrmc robot check: all steps passed" in out
    assert "fall manager: none under LoLA" in out
    assert stiffness.max() == 0.0  # what the simulated LoLA was last told


@pytest.mark.parametrize("lies, step, found", [
    ({"sensor_overrides": {"Accelerometer": {2: -40.0}}}, "step 2", "accelerometer |a|"),
    ({"sensor_overrides": {"Battery": {0: 0.05}}}, "step 3", "battery at 5 %"),
    ({"frozen_joints": ("LHipPitch",)}, "step 5", "LHipPitch did not move"),
])
def test_the_check_stops_where_the_simulated_robot_lies(lola_socket_path, capsys, lies, step, found):
    rc, out, stiffness = _check_lola(lola_socket_path, capsys, **lies)
    assert rc == EXIT_SURPRISE
    last = [line for line in out.splitlines() if line.startswith("mrmc robot check:")]
    assert len(last) == 1 and last[0].startswith(f"mrmc robot check: {step} ") and found in last[0], out
    assert "all steps passed" not in out
    # It went no further than the surprise, and left the robot rested.
    later = int(step.split()[1]) + 1
    assert f"[{later}/7]" not in out
    assert "the robot was rested" in out and stiffness.max() == 0.0


def test_a_step_not_confirmed_stops_the_check(lola_socket_path, capsys):
    from sim_bridge.servers.lola import LolaSimServer

    answers = iter(["y", "y", "n"])
    with LolaSimServer(socket_path=str(lola_socket_path)):
        url = f"lola://{lola_socket_path}"
        rc = run_check(create_endpoint(url), url=url, ask=lambda prompt: next(answers))
    out = capsys.readouterr().out
    assert rc == 0 and "stopped before step 3 (not confirmed)" in out and "[4/7]" not in out


@pytest.mark.skipif(importlib.util.find_spec("qi") is None, reason="qi (mrmc[naoqi]) is not installed")
def test_the_check_passes_every_step_on_naoqi(capsys):
    from sim_bridge.servers.naoqi import NaoqiSimServer

    with NaoqiSimServer(port=0) as server:
        rc = run_check(create_endpoint(server.naoqi_url), url=server.naoqi_url, yes=True)
        rested = server.state.calls.get("ALMotion.rest", 0)
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "fall manager: on" in out and "LHipPitch: commanded" in out and rested == 1


def test_dry_run_connects_to_nothing():
    proc = subprocess.run([sys.executable, "-m", "tools.cli", "robot", "check", "--endpoint", "lola:///nowhere/robocup",
                           "--dry-run"], cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)), capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("\n[") == 7 and "[5/7] move LHipPitch by 2 degrees" in proc.stdout


def test_an_unreachable_robot_is_one_line_and_exit_3(tmp_path):
    config = tmp_path / "quick.toml"
    config.write_text("[endpoint.options]\nconnect_timeout_s = 0.3\n")
    proc = subprocess.run([sys.executable, "-m", "tools.cli", "robot", "check", "--endpoint",
                           f"lola://{tmp_path}/absent", "--config", str(config), "--yes"], cwd=REPO,
                          env=dict(os.environ, PYTHONPATH=str(REPO)),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 3
    assert proc.stdout.strip().splitlines()[-1].startswith("mrmc robot check: step 1 (connect): cannot connect to LoLA")
