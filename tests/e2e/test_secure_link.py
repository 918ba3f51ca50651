"""The link a trusted teacher moves the robot through: mutual TLS + access control from `mrmc keys init`,
user/password, and a client-mode deployment through a Zenoh router. Real sessions on loopback, a real
daemon on the simulated Nao, the .rrd read back."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import zenoh

from robot_side.config import EndpointConfig, load_config
from robot_side.daemon import run_daemon
from robot_side.recording.logger import FLAG_SERIES
from robot_side.link.transport import (
    Keys,
    ZenohConfigError,
    loopback_endpoint,
    make_config,
    open_session,
)
from robot_side.link.wire import decode_state
from teleop.devices.scripted.configuration_scripted import ScriptedConfig
from teleop.devices.scripted.scripted import ScriptedTeacher
from teleop.profiles import load_profile
from teleop.publisher import main as publish
from teleop.stop_sender import StopSender
from tools.ops.keys import init_keys
from tools.logs.reader import RrdLog
from tools.ops.scripted_session import free_tcp_port

KEYS = Keys("mrmc", "testbot")
ALICE, EVE = 0xA11CE, 0xEEE
INTERVENING = FLAG_SERIES.index("intervening")


def _teacher(seconds_on: float = 5.0) -> ScriptedTeacher:
    return ScriptedTeacher(ScriptedConfig(script="sine", start_delay_s=0.0, window_on_s=seconds_on, amplitude=0.5))


def _wait_for(states: list, n: int = 1, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while len(states) < n and time.monotonic() < deadline:
        time.sleep(0.02)
    assert len(states) >= n, "no robot state arrived"


def test_keys_init_writes_configs_zenoh_loads(tmp_path):
    issued = init_keys(tmp_path / "k", robot="nao", teachers=["alice", "bob"], observers=["eve"])
    for path in (issued.robot_config, *issued.peer_configs.values()):
        zenoh.Config.from_file(str(path))  # zenoh's own loader accepts every file
    robot = json.loads(issued.robot_config.read_text())
    acl = robot["access_control"]
    assert acl["enabled"] and acl["default_permission"] == "deny"
    subjects = {s["id"]: s["cert_common_names"] for s in acl["subjects"]}
    assert subjects["teachers"] == ["alice", "bob"] and set(subjects["authenticated"]) == {"nao", "alice", "bob", "eve"}
    assert robot["listen"]["endpoints"] == ["tls/127.0.0.1:7447"]
    assert (tmp_path / "k" / "ca.key").stat().st_mode & 0o777 == 0o600
    with pytest.raises(ValueError, match="already holds"):
        init_keys(tmp_path / "k", robot="nao", teachers=["alice"])
    with pytest.raises(ValueError, match="must all differ"):
        init_keys(tmp_path / "k2", robot="nao", teachers=["nao"])


def test_only_a_teacher_certificate_moves_the_robot(tmp_path):
    port = free_tcp_port()
    issued = init_keys(tmp_path / "keys", robot="testbot", teachers=["alice"], observers=["eve"],
                       listen=f"tls/127.0.0.1:{port}")
    base = load_config()
    config = dataclasses.replace(
        base, zenoh=dataclasses.replace(base.zenoh, robot="testbot", config_file=str(issued.robot_config)),
        endpoint=EndpointConfig(url="sim"))
    rrd = tmp_path / "secure.rrd"
    stop = threading.Event()
    out: dict = {}

    def teachers():
        try:
            eve = zenoh.open(make_config(config_file=issued.peer_configs["eve"]))
            eve_states: list = []
            eve.declare_subscriber(KEYS.state, lambda s: eve_states.append(decode_state(s.payload.to_bytes())))
            _wait_for(eve_states)  # a valid certificate of a non-teacher name may read the state
            # No certificate: mutual TLS refuses the link (a client cannot open its session).
            bare = zenoh.Config()
            bare.insert_json5("mode", '"client"')
            bare.insert_json5("connect/endpoints", json.dumps([f"tls/127.0.0.1:{port}"]))
            bare.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(tmp_path / "keys" / "ca.pem")))
            try:
                open_session(bare, what="no certificate").close()
                out["bare_opened"] = True
            except ZenohConfigError:
                out["bare_opened"] = False
            # eve streams corrections with the deadman held all along; alice teaches with a real teleop.
            eve_pub = eve.declare_publisher(KEYS.correction)
            eve_stop = threading.Event()

            def eve_stream():
                from robot_side.link import wire
                seq = 0
                while not eve_stop.is_set():
                    eve_pub.put(wire.encode_correction(wire.CorrectionSample(
                        seq, time.monotonic_ns(), EVE, (0.2, 0.2, 0.2, 0.2), 0, True)))
                    seq += 1
                    time.sleep(0.002)
                out["eve_sent"] = seq

            t = threading.Thread(target=eve_stream)
            t.start()
            out["alice"] = publish(make_config(config_file=issued.peer_configs["alice"]), KEYS, device=_teacher(),
                                   profile=load_profile("scripted_joint"), rate_hz=1000.0, seconds=1.5,
                                   sender_id=ALICE)
            eve_stop.set()
            t.join()
            time.sleep(0.3)
            # Any authenticated peer may STOP, not only a teacher.
            StopSender(eve, KEYS, sender_id=EVE).stop()
            time.sleep(0.5)
            out["eve_states"] = len(eve_states)
            out["eve_saw_stop"] = any(s.stopped and s.stopped_by == EVE for s in eve_states)
            eve.close()
        finally:
            stop.set()

    thread = threading.Thread(target=teachers)
    thread.start()
    summary = run_daemon(config, seconds=60.0, record_path=rrd, stop_event=stop)
    thread.join()
    alice = out["alice"]
    assert out["bare_opened"] is False
    assert out["eve_sent"] > 100 and out["eve_states"] > 20 and out["eve_saw_stop"]
    # Every sample that reached the daemon is alice's (+ her release sample); eve's never arrived.
    assert summary.intake["arrived"] == alice.sent + 1 and summary.rejected == 0
    assert summary.nonzero_corrected_ticks > 10
    assert alice.states_received > 20 and alice.robot_status == "holder"
    assert summary.stop["stopped"] and summary.stop["stopped_by"] == EVE
    log = RrdLog.load(rrd)
    teacher = log.series("teacher/samples", index="teacher_time").values
    assert set(teacher[:, 5].tolist()) == {float(ALICE)} and teacher[:, 6].all()
    flags = log.series("robot/flags").values
    applied = log.series("robot/correction/applied").values
    holder = log.series("robot/lease").values[:, 0]
    on = flags[:, INTERVENING] == 1.0
    assert on.sum() > 10 and np.abs(applied[on]).max() > 0.005
    assert np.all(holder[on] == float(ALICE))
    stopped = log.series("robot/stop").values
    k_stop = summary.stop["stop_tick"]
    assert stopped[k_stop:, 0].all() and not stopped[:k_stop, 0].any()
    assert np.all(stopped[k_stop:, 2] == float(EVE)) and np.all(applied[k_stop:] == 0.0)


def test_password_authentication(tmp_path):
    port = free_tcp_port()
    issued = init_keys(tmp_path / "keys", robot="testbot", teachers=["alice"], listen=f"tls/127.0.0.1:{port}",
                       password=True)
    with zenoh.open(make_config(config_file=issued.robot_config)):  # passwords.txt is named relative to it
        conf = json.loads(issued.peer_configs["alice"].read_text())
        conf["mode"] = "client"  # a client fails to open when its link is refused
        good = tmp_path / "good.json5"
        good.write_text(json.dumps(conf))
        open_session(make_config(config_file=good)).close()
        conf["transport"]["auth"]["usrpwd"]["password"] = "not-the-password"
        bad = tmp_path / "bad.json5"
        bad.write_text(json.dumps(conf))
        with pytest.raises(ZenohConfigError, match="cannot open"):
            open_session(make_config(config_file=bad))


def test_a_copied_keys_folder_and_a_lone_teacher_file_still_open_the_tls_link(tmp_path, monkeypatch):
    # Before, the .json5 files named the keys by absolute path: copied elsewhere they named nothing.
    port = free_tcp_port()
    init_keys(tmp_path / "made", robot="testbot", teachers=["alice"], listen=f"tls/127.0.0.1:{port}", password=True)
    robot_dir = tmp_path / "robot-laptop" / "keys"
    shutil.copytree(tmp_path / "made", robot_dir)              # the robot's copy of the whole folder
    alice_file = tmp_path / "alice-machine" / "alice.json5"
    alice_file.parent.mkdir()
    shutil.copy(tmp_path / "made" / "alice.json5", alice_file)  # alice gets her file alone
    shutil.rmtree(tmp_path / "made")
    assert "made" not in alice_file.read_text() and "made" not in (robot_dir / "robot.json5").read_text()
    assert alice_file.stat().st_mode & 0o777 == 0o600            # it holds her private key
    elsewhere = tmp_path / "some" / "other" / "folder"
    elsewhere.mkdir(parents=True)
    monkeypatch.chdir(elsewhere)                                 # relative names resolve against the file, not here
    got = []
    with zenoh.open(make_config(config_file=robot_dir / "robot.json5")) as robot:
        sub = robot.declare_subscriber(KEYS.correction, lambda sample: got.append(bytes(sample.payload)))
        conf = json.loads(alice_file.read_text())
        conf["mode"] = "client"  # a client fails to open when its link is refused
        alice_file.write_text(json.dumps(conf))
        with open_session(make_config(config_file=alice_file)) as alice:
            pub = alice.declare_publisher(KEYS.correction)
            deadline = time.monotonic() + 10.0
            while not got and time.monotonic() < deadline:
                pub.put(b"over mutual TLS")
                time.sleep(0.05)
        sub.undeclare()
    assert got and got[0] == b"over mutual TLS"


def _router(kind: str, port: int, tmp_path):
    if kind == "mrmc":
        cmd = [sys.executable, "-m", "tools.cli", "router", "--listen", loopback_endpoint(port)]
    else:
        conf = tmp_path / "zenohd.json5"
        conf.write_text(json.dumps({"mode": "router", "listen": {"endpoints": [loopback_endpoint(port)]},
                                    "scouting": {"multicast": {"enabled": False}},
                                    "transport": {"unicast": {"lowlatency": True, "qos": {"enabled": False}}}}))
        cmd = ["zenohd", "-c", str(conf)]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)


@pytest.mark.parametrize("kind", ["mrmc", "zenohd"])
def test_client_mode_daemon_and_teleop_through_a_router(tmp_path, kind):
    if kind == "zenohd" and shutil.which("zenohd") is None:
        pytest.skip("zenohd is not installed here (the router from zenoh's own library is tested instead)")
    port = free_tcp_port()
    router = _router(kind, port, tmp_path)
    try:
        if kind == "mrmc":
            assert router.stdout.readline().startswith("router ")
        else:
            time.sleep(1.0)
        base = load_config()
        config = dataclasses.replace(
            base, zenoh=dataclasses.replace(base.zenoh, robot="testbot", mode="client", listen=(),
                                            connect=(loopback_endpoint(port),)),
            endpoint=EndpointConfig(url="standin"))
        stop = threading.Event()
        out: dict = {}

        def teach():
            try:
                conf = make_config(connect=[loopback_endpoint(port)], mode="client")
                out["stats"] = publish(conf, KEYS, device=_teacher(), profile=load_profile("scripted_joint"),
                                       rate_hz=1000.0, seconds=2.0, sender_id=ALICE)
                time.sleep(0.3)
            finally:
                stop.set()

        thread = threading.Thread(target=teach)
        thread.start()
        summary = run_daemon(config, seconds=60.0, stop_event=stop)
        thread.join()
    finally:
        router.terminate()
        router.wait(timeout=10)
    stats = out["stats"]
    # The 1 kHz stream intact through the router: every sample (and the release) arrived, no gap.
    # (sent < 2000 only where the pacer counted overruns: this process also runs the daemon.)
    assert stats.sent >= 1900 or (stats.overruns > 0 and stats.sent > 500), stats
    # A new session's first samples may go out before the router has the daemon's subscription;
    # once the stream flows nothing is lost (no sequence gap).
    assert stats.sent + 1 - 50 <= summary.intake["accepted"] <= stats.sent + 1
    # On a contended machine (a tick or the pacer overran) the robot's bounded ring may drop an
    # oldest sample before the late tick drains it, which shows as a gap (seen once beside a helper's load).
    contended = summary.overruns > 0 or stats.overruns > 0 or summary.late > 0
    assert summary.intake["gaps"] == 0 or (contended and summary.intake["gaps"] <= 10), (summary.intake, stats)
    assert summary.nonzero_corrected_ticks > 10
    assert stats.states_received > 20
