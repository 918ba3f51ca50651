import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh

from robot_side.link.transport import Keys, loopback_endpoint, make_config
from robot_side.link.wire import decode_correction

MRMC = [sys.executable, "-m", "tools.cli"]
ROOT = Path(__file__).resolve().parents[2]


def run_env() -> dict:
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", PYTHONPATH=str(ROOT))
    return env


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_teleop_scripted_exits_on_signal_within_2_s(tcp_port, signum):
    keys = Keys(prefix="mrmctest", robot=f"cli{tcp_port}")
    got: list[bytes] = []
    with zenoh.open(make_config(listen=[loopback_endpoint(tcp_port)])) as robot:
        robot.declare_subscriber(keys.correction, lambda s: got.append(s.payload.to_bytes()))
        proc = subprocess.Popen(
            [*MRMC, "teleop", "--device", "scripted", "--script", "sine", "--prefix", "mrmctest",
             "--robot", f"cli{tcp_port}", "--connect", loopback_endpoint(tcp_port), "--json"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=run_env(), cwd=ROOT)
        try:
            deadline = time.monotonic() + 20
            while len(got) < 200 and time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.05)
            assert len(got) >= 200, proc.stderr.read() if proc.poll() is not None else "no samples"
            t0 = time.monotonic()
            proc.send_signal(signum)
            out, err = proc.communicate(timeout=5)
            exit_s = time.monotonic() - t0
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert exit_s < 2.0, exit_s
    assert proc.returncode == 0, err
    lines = [line for line in out.splitlines() if line.strip()]
    assert len(lines) == 1  # exactly one JSON object on stdout
    result = json.loads(lines[0])
    assert result["device"] == "scripted" and result["profile"] == "scripted_joint"
    for key in ("sent", "late", "device_errors", "disconnected_ticks"):
        assert isinstance(result[key], int)
    assert result["sent"] >= 200
    last = decode_correction(got[-1])
    assert not last.deadman  # released on the way out


def test_bad_profile_fails_with_file_and_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('space = "joint"\nscale = 2\n')
    proc = subprocess.run([*MRMC, "teleop", "--device", "scripted", "--profile", str(bad), "--seconds", "1"],
                          capture_output=True, text=True, env=run_env(), cwd=ROOT, timeout=30)
    assert proc.returncode == 2
    assert str(bad) in proc.stderr and "scale" in proc.stderr and "allowed" in proc.stderr


def test_missing_wiimote_fails_clearly():
    proc = subprocess.run([*MRMC, "teleop", "--device", "wiimote", "--seconds", "1"],
                          capture_output=True, text=True, env=run_env(), cwd=ROOT, timeout=30)
    assert proc.returncode == 1
    assert "Nintendo Wii Remote" in proc.stderr


def test_teleop_without_a_daemon_warns_while_running_and_in_its_summary(tcp_port):
    """No daemon at the endpoint: not a silent exit 0 with states_received=0."""
    done = subprocess.run(
        [*MRMC, "teleop", "--device", "scripted", "--script", "idle", "--connect", loopback_endpoint(tcp_port),
         "--seconds", "3", "--json"],
        capture_output=True, text=True, env=run_env(), cwd=ROOT, timeout=60)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["states_received"] == 0 and result["sent"] > 500
    warnings = result["link_warnings"]
    assert any("no robot state on mrmc/nao/state for 2 s" in w for w in warnings)
    assert any("during the whole run" in w for w in warnings)
    assert "is the robot daemon running" in done.stderr  # said while running, on stderr


@pytest.mark.parametrize("device", ["gamepad", "wiimote"])
def test_no_device_plugged_in_is_one_line_and_exit_1_for_the_gamepad_as_for_the_wiimote(device):
    # Before, the gamepad waited forever for a pad; the Wiimote exited 1 at once.
    proc = subprocess.run([*MRMC, "teleop", "--device", device, "--seconds", "30", "--view", "none"],
                          capture_output=True, text=True, env=run_env(), cwd=ROOT, timeout=60)
    assert proc.returncode == 1
    first_word = "gamepad" if device == "gamepad" else "orientation"
    errors = [line for line in proc.stderr.splitlines() if line.startswith(f"mrmc teleop: {first_word}")]
    assert len(errors) == 1 and "Traceback" not in proc.stderr, proc.stderr


def test_the_exit_summary_is_a_few_labelled_lines_not_a_line_of_reprs(tcp_port):
    done = subprocess.run(
        [*MRMC, "teleop", "--device", "scripted", "--script", "idle", "--connect", loopback_endpoint(tcp_port),
         "--seconds", "1", "--view", "none"],
        capture_output=True, text=True, env=run_env(), cwd=ROOT, timeout=60)
    lines = done.stdout.strip().splitlines()
    assert done.returncode == 0 and 4 <= len(lines) <= 12, done.stdout
    labels = [line.split()[0] for line in lines]
    assert labels[:4] == ["device", "sent", "deadman", "robot"]
    assert all(len(line) < 200 for line in lines) and "{" not in done.stdout and "=" not in done.stdout
