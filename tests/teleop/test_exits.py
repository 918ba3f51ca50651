"""`mrmc teleop`, `mrmc stop` and `mrmc keys init` as a person meets them: each way a teacher can
stream into nothing ends with one line and its own exit code (the README's "Errors and exit
codes" table), through the real commands in subprocesses, against real daemons and links."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh

from robot_side.config import EndpointConfig, load_config
from robot_side.daemon import RobotDaemon
from robot_side.link.transport import loopback_endpoint, make_config
from tools.ops.keys import init_keys, start_commands
from tools.ops.scripted_session import free_tcp_port

REPO = Path(__file__).resolve().parents[2]


def _mrmc(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tools.cli", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout_s)


def _teleop(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess:
    # No --seconds: a run that streams into nothing must end by itself.
    return _mrmc("teleop", "--device", "scripted", "--script", "idle", "--view", "none", *args, timeout_s=timeout_s)


def _last_line(err: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def _daemon(port: int, *, zenoh_config: str | None = None, **changes):
    base = load_config()
    zc = dataclasses.replace(base.zenoh, listen=(loopback_endpoint(port),))
    if zenoh_config is not None:
        zc = dataclasses.replace(zc, config_file=zenoh_config, robot="testbot")
    config = dataclasses.replace(base, endpoint=EndpointConfig(url="standin"), zenoh=zc, **changes)
    return RobotDaemon(config)


def _while_running(daemon: RobotDaemon, body):
    """Run ``body()`` in a thread while the daemon ticks; its result once it returns."""
    stop = threading.Event()
    out: dict = {}

    def run():
        try:
            out["result"] = body()
        except BaseException as exc:  # noqa: BLE001 - re-raised in the test thread
            out["error"] = exc
        finally:
            stop.set()

    t = threading.Thread(target=run)
    with daemon:
        t.start()
        daemon.run(seconds=120.0, stop_event=stop)
    t.join()
    if "error" in out:
        raise out["error"]
    return out["result"]


def test_nothing_listening_ends_with_no_link_exit_4():
    port = free_tcp_port()
    t0 = time.monotonic()
    proc = _teleop("--connect", loopback_endpoint(port), "--wait-robot-s", "1.5")
    line = _last_line(proc.stderr)
    assert proc.returncode == 4, proc.stderr[-2000:]
    assert line.startswith("mrmc teleop: no robot state within 1.5 s: not confirmed: no link"), line
    assert time.monotonic() - t0 < 30 and "Traceback" not in proc.stderr


def test_a_link_without_a_robot_ends_with_exit_4_saying_so():
    port = free_tcp_port()
    with zenoh.open(make_config(listen=[loopback_endpoint(port)])):  # someone answers, no daemon
        proc = _teleop("--connect", loopback_endpoint(port), "--wait-robot-s", "1.5")
    line = _last_line(proc.stderr)
    assert proc.returncode == 4, proc.stderr[-2000:]
    assert "a link, but no robot daemon answers" in line and line.startswith("mrmc teleop: "), line


def test_missing_key_files_end_with_exit_2_naming_the_file(tmp_path):
    # `keys init` embeds the keys in the .json5; a configuration written by hand names the files
    # (relative names: from the configuration's folder), and one of them is gone.
    issued = init_keys(tmp_path / "keys", robot="testbot", teachers=["alice"])
    conf = json.loads(issued.peer_configs["alice"].read_text())
    tls = conf["transport"]["link"]["tls"]
    for key, file in (("root_ca_certificate", "ca.pem"), ("connect_private_key", "alice.key"),
                      ("connect_certificate", "alice.pem")):
        del tls[f"{key}_base64"]
        tls[key] = file
    by_hand = tmp_path / "keys" / "alice-files.json5"
    by_hand.write_text(json.dumps(conf))
    (tmp_path / "keys" / "alice.key").unlink()
    proc = _teleop("--zenoh-config", str(by_hand))
    assert proc.returncode == 2, proc.stderr[-2000:]
    line = _last_line(proc.stderr)
    assert "alice.key: no such file" in line and "connect_private_key" in line, line
    assert "Traceback" not in proc.stderr


def test_a_refused_teacher_ends_with_exit_5_naming_the_reason(tmp_path):
    """A joint-space teacher at a task-space robot (`space`), and a second teacher while the first
    holds the lease (`not_lease_holder`)."""
    port = free_tcp_port()
    base = load_config()
    daemon = _daemon(port, correction=dataclasses.replace(base.correction, space="task"))
    proc = _while_running(daemon, lambda: _teleop("--connect", loopback_endpoint(port), "--refused-s", "1"))
    assert proc.returncode == 5, proc.stderr[-2000:]
    line = _last_line(proc.stderr)
    assert line.startswith("mrmc teleop: the robot has refused this teacher's samples for 1 s: space"), line

    port = free_tcp_port()

    def two():
        first = subprocess.Popen([sys.executable, "-m", "tools.cli", "teleop", "--device", "scripted", "--script",
                                  "idle", "--view", "none", "--connect", loopback_endpoint(port), "--profile",
                                  str(_no_deadman_profile(tmp_path)), "--sender-id", "1"],
                                 cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            time.sleep(2.0)
            return _teleop("--connect", loopback_endpoint(port), "--profile", str(_no_deadman_profile(tmp_path)),
                           "--sender-id", "2", "--refused-s", "1")
        finally:
            first.terminate()
            first.wait()

    proc = _while_running(_daemon(port), two)
    assert proc.returncode == 5, proc.stderr[-2000:]
    line = _last_line(proc.stderr)
    assert "refused this teacher's samples for 1 s: not_lease_holder (another teacher holds the robot (sender " \
           "00000001))" in line, line


def _no_deadman_profile(tmp_path: Path) -> Path:
    """A constant correction that asks for the lease at once (no deadman needed)."""
    path = tmp_path / "constant.toml"
    lines = ['description = "constant"', 'device = "any"', 'space = "joint"', "[deadman]", "required = false"]
    for sig in ("C_roll_left", "C_pitch_left", "C_roll_right", "C_pitch_right"):
        lines += [f"[signals.{sig}]", 'source = "zero"', "offset = 0.01"]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_an_observer_certificate_ends_with_exit_6_and_keys_init_gives_it_no_teleop_command(tmp_path):
    port = free_tcp_port()
    issued = init_keys(tmp_path / "keys", robot="testbot", teachers=["alice"], observers=["eve"],
                       listen=f"tls/127.0.0.1:{port}")
    daemon = _daemon(port, zenoh_config=str(issued.robot_config))
    proc = _while_running(daemon, lambda: _teleop("--zenoh-config", str(issued.peer_configs["eve"]), "--robot",
                                                  "testbot", "--refused-s", "1.5"))
    assert proc.returncode == 6, proc.stderr[-2000:]
    line = _last_line(proc.stderr)
    assert "has not heard this teacher's samples for 1.5 s although its state arrives" in line, line
    lines = start_commands(issued, teachers=["alice"], observers=["eve"])
    (eve,) = [ln for ln in lines if ln.startswith("eve:")]
    (alice,) = [ln for ln in lines if ln.startswith("alice:")]
    assert "mrmc teleop" not in eve and "mrmc stop --zenoh-config" in eve
    assert "mrmc teleop --zenoh-config" in alice


def test_mrmc_stop_without_a_link_says_so_exit_3():
    proc = _mrmc("stop", "--connect", loopback_endpoint(free_tcp_port()), "--wait-s", "1")
    assert proc.returncode == 3, proc.stderr[-2000:]
    assert _last_line(proc.stderr).startswith("mrmc stop: not confirmed: no link"), proc.stderr


def test_teleop_shows_the_robot_waiting_for_an_estop_check_in():
    port = free_tcp_port()
    base = load_config()
    daemon = _daemon(port, safety=dataclasses.replace(base.safety, estop_heartbeat_ms=200.0))
    proc = _while_running(daemon, lambda: _teleop("--connect", loopback_endpoint(port), "--seconds", "2", "--json"))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "waits for an E-stop check-in (mrmc estop): nothing applies" in proc.stderr


@pytest.mark.parametrize(("flags", "said"), [({"waiting_estop": True}, "waiting for E-stop check-in"),
                                             ({"approaching": True}, "moving to the walk's start posture")])
def test_the_views_name_why_nothing_applies(flags, said):
    from robot_side.link.wire import RobotState
    from teleop.live_view import robot_says
    from teleop.publisher import LinkState

    state = RobotState(0, 0, 0, 0, 0, 0, False, False, **flags)
    assert robot_says(LinkState(True, 0.01, False, False, state=state)) == said


@pytest.mark.parametrize("status", ["version", "stopped", "channels", "late"])
def test_every_refusal_the_robot_reports_ends_with_exit_5_naming_it(status, tcp_port):
    """What the robot's state says of this sender is all teleop goes by: a broadcaster of robot
    states (as the daemon sends them) reporting ``status`` for sender 7."""
    from robot_side.link.transport import Keys
    from robot_side.link.wire import RobotState, SenderStatus, encode_state

    keys = Keys()
    done = threading.Event()
    with zenoh.open(make_config(listen=[loopback_endpoint(tcp_port)])) as robot:
        pub = robot.declare_publisher(keys.state)

        def broadcast():
            k = 0
            while not done.is_set():
                pub.put(encode_state(RobotState(k, time.monotonic_ns(), k, 0, 0, 0, False, False,
                                                stopped=status == "stopped",
                                                senders=(SenderStatus(7, status),))))
                k += 1
                time.sleep(0.02)

        t = threading.Thread(target=broadcast)
        t.start()
        try:
            proc = _teleop("--connect", loopback_endpoint(tcp_port), "--sender-id", "7", "--refused-s", "1")
        finally:
            done.set()
            t.join()
    assert proc.returncode == 5, proc.stderr[-2000:]
    assert f"refused this teacher's samples for 1 s: {status} (" in _last_line(proc.stderr)
