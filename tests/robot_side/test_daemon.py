"""The daemon in-process and as `mrmc robot`: real Zenoh on loopback, real .rrd files read back."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from robot_side.link import wire
from robot_side.config import EndpointConfig, ZenohConfig
from robot_side.daemon import run_daemon
from robot_side.recording.logger import FLAG_SERIES
from robot_side.nao_model.body import JOINT_INDEX
from robot_side.safety.limits import safe_posture
from robot_side.link.transport import Keys, loopback_endpoint, make_config
from robot_side.walk.cycle import standing_cycle
from tools.logs.reader import RrdLog

REPO = Path(__file__).resolve().parents[2]
V = (0.04, -0.02, 0.03, 0.01)
INTERVENING = FLAG_SERIES.index("intervening")
RECEIVED = FLAG_SERIES.index("received")


class Teacher:
    """A teacher-side session: listens on the port the daemon connects to, collects robot states."""

    def __init__(self, port, keys):
        self.keys = keys
        self.session = zenoh.open(make_config(listen=[loopback_endpoint(port)]))
        self.states = []
        self._sub = self.session.declare_subscriber(keys.state, lambda s: self.states.append(
            wire.decode_state(s.payload.to_bytes())))
        self.pub = self.session.declare_publisher(keys.correction)
        self.sent = 0
        self.junk = {"magic": 0, "size": 0}
        self.last_put_ns = 0

    def stream(self, *, seconds, rate_hz=1000.0):
        deadline = time.monotonic() + 5.0
        while not self.states and time.monotonic() < deadline:
            time.sleep(0.01)
        assert self.states, "the daemon never broadcast its state"
        time.sleep(0.2)  # some ticks without a teacher first
        period = 1.0 / rate_hz
        t_end = time.monotonic() + seconds
        seq = 0
        next_t = time.monotonic()
        while time.monotonic() < t_end:
            self.pub.put(wire.encode_correction(wire.CorrectionSample(
                seq, time.monotonic_ns(), 7, V, 0, True, wire.CorrectionSpace.JOINT)))
            self.last_put_ns = time.monotonic_ns()
            self.sent += 1
            seq += 1
            if seq % 50 == 0:
                self.pub.put(b"garbage-bytes-not-a-sample")
                self.pub.put(b"MR\x01\x01tooshort")
                self.junk["magic"] += 1
                self.junk["size"] += 1
            next_t += period
            time.sleep(max(0.0, next_t - time.monotonic()))
        # Then it goes silent with the deadman "held", like a killed teleop process.

    def close(self):
        self._sub.undeclare()
        self.session.close()


@pytest.fixture
def teacher(tcp_port):
    t = Teacher(tcp_port, Keys("mrmc", "testbot"))
    yield t
    t.close()


def test_daemon_applies_fresh_corrections_and_drops_stale_ones(tmp_path, daemon_config, teacher, tcp_port):
    config = dataclasses.replace(
        daemon_config, zenoh=ZenohConfig("mrmc", "testbot", (), (loopback_endpoint(tcp_port),)))
    thread = threading.Thread(target=teacher.stream, kwargs={"seconds": 0.8})
    thread.start()
    rrd = tmp_path / "session.rrd"
    try:
        summary = run_daemon(config, seconds=2.0, record_path=rrd)
    finally:
        thread.join()
    assert summary.ticks == 100
    assert summary.overruns <= 2
    assert summary.corrected_ticks >= 20 and summary.nonzero_corrected_ticks == summary.corrected_ticks
    assert summary.rejected_by_reason == teacher.junk  # every malformed message counted by reason
    assert summary.intake["accepted"] == teacher.sent and summary.intake["gaps"] == 0
    assert summary.distance_m is not None and summary.distance_m > 0.0
    assert summary.duration_s == pytest.approx(2.0, abs=0.15)  # the loop kept its rate
    timings = summary.timings
    assert timings.tick_work_ms.shape == (100,) and np.isnan(timings.period_error_ms[0])

    log = RrdLog.load(rrd)
    flags = log.series("robot/flags")
    assert flags.index.tolist() == list(range(100))
    intervening = flags.values[:, INTERVENING] == 1.0
    assert intervening.sum() == summary.intervening_ticks >= 20
    applied = log.series("robot/correction/applied").values
    assert np.allclose(applied[intervening], V, atol=1e-6)
    assert np.all(applied[~intervening] == 0.0)
    deltas = log.series("robot/correction/joint_deltas").values
    assert np.allclose(deltas[intervening, JOINT_INDEX["LHipRoll"]], V[0], atol=1e-6)
    assert np.allclose(deltas[intervening, JOINT_INDEX["LAnkleRoll"]], -V[0], atol=1e-6)
    assert np.allclose(deltas[intervening, JOINT_INDEX["RHipPitch"]], V[3], atol=1e-6)
    # The received correction is absent (not zero) on ticks without a fresh sample.
    received_ticks = set(log.index_values("robot/correction/received").tolist())
    assert received_ticks and received_ticks < set(range(100))

    # Staleness on the log's own clocks: the tick "time" and the teacher's receipt time share an origin.
    tick_time_ns = log.series("robot/flags", index="time").index
    teacher_recv_ns = log.series("teacher/samples", index="teacher_time").index
    assert len(teacher_recv_ns) == teacher.sent
    last_recv = teacher_recv_ns.max()
    first_recv = teacher_recv_ns.min()
    after = tick_time_ns > last_recv + 100_000_000
    during = (tick_time_ns >= first_recv + 1_000_000) & (tick_time_ns <= last_recv)
    assert after.sum() > 10 and during.sum() > 20
    assert not intervening[after].any()  # within 100 ms of the last sample: not intervening
    assert intervening[during].all()
    # The robot keeps walking on its model throughout.
    phase = log.series("robot/walk/phase").values[:, 0]
    assert phase.tolist() == [k % 52 for k in range(100)]

    states = list(teacher.states)
    assert any(s.intervening for s in states) and not states[-1].intervening
    corrected = [s for s in states if s.intervening]
    assert all(np.allclose(s.action, V, atol=1e-6) for s in corrected)
    assert all(len(s.sensors) == 7 for s in states)


def test_fall_stops_walking_and_holds_the_crouch(tmp_path, daemon_config):
    config = dataclasses.replace(
        daemon_config, endpoint=EndpointConfig("standin", {"push_roll_rad": 1.5, "push_after_ticks": 10}))
    rrd = tmp_path / "fall.rrd"
    summary = run_daemon(config, seconds=1.6, record_path=rrd)
    assert summary.fallen and summary.fell_at_tick is not None and summary.fell_at_tick > 10
    log = RrdLog.load(rrd)
    fallen = log.series("robot/flags").values[:, FLAG_SERIES.index("fallen")] == 1.0
    k = summary.fell_at_tick
    assert not fallen[:k].any() and fallen[k:].all()
    phase = log.series("robot/walk/phase").values[:, 0]
    assert np.all(phase[k:] == phase[k])  # walking stopped
    command = log.series("robot/action/command").values
    assert np.allclose(command[-1], safe_posture(), atol=1e-3)  # reached and holds the crouch
    steps = np.abs(np.diff(command, axis=0))
    assert steps.max() <= config.safety.max_joint_speed_radps * 0.02 + 1e-9  # never faster than allowed
    # Once the crouch is held the run ends, with the fall's own exit code.
    assert summary.failure.kind == "fallen" and summary.exit_code == 8 and summary.ticks < 80


def test_a_robot_lying_at_the_start_is_not_driven(daemon_config):
    config = dataclasses.replace(daemon_config, endpoint=EndpointConfig("standin", {"start": "lying"}))
    summary = run_daemon(config, seconds=1.0)
    assert summary.failure.kind == "fallen" and summary.exit_code == 8 and summary.ticks == 0
    assert "not driven" in summary.failure.detail and "not upright" in summary.failure.detail
    assert summary.safe_posture.how == "none"


def test_from_a_crouch_the_walk_starts_after_an_in_step_approach(tmp_path, daemon_config):
    """From the crouch (the safe posture) to the walk's start posture: every joint in step, no leg
    joint faster than [safety] start_speed_radps, the walk's phase 0 only once arrived."""
    from robot_side.walk.cycle import default_cycle_path, load_cycle
    from robot_side.walk.start_posture import LEG_JOINTS

    config = dataclasses.replace(daemon_config, walk=dataclasses.replace(daemon_config.walk, cycle="default"),
                                 endpoint=EndpointConfig("standin", {"start": "crouched"}))
    rrd = tmp_path / "approach.rrd"
    summary = run_daemon(config, seconds=0.5, record_path=rrd)
    (approach,) = summary.start_posture
    goal = load_cycle(default_cycle_path()).command(0)
    assert approach["max_leg_delta_rad"] == pytest.approx(np.abs(goal - safe_posture())[LEG_JOINTS].max(), abs=1e-6)
    n = approach["ticks"]
    assert approach["seconds"] >= approach["max_leg_delta_rad"] / config.safety.start_speed_radps - 1e-9
    assert summary.ticks == n + 25 and approach["tick"] == n - 1
    log = RrdLog.load(rrd)
    command = log.series("robot/action/command").values
    phase = log.series("robot/walk/phase").values[:, 0]
    legs = np.abs(np.diff(command[:n], axis=0))[:, LEG_JOINTS]
    assert legs.max() <= config.safety.start_speed_radps * 0.02 + 1e-9
    # In step: every joint covers the same fraction of its way each tick.
    frac = (command[:n] - safe_posture()) / np.where(np.abs(goal - safe_posture()) > 1e-6, goal - safe_posture(), 1)
    moving = np.abs(goal - safe_posture()) > 1e-3
    assert np.allclose(frac[:, moving], frac[:, moving][:, :1], atol=1e-6)
    assert np.allclose(command[n - 1], goal, atol=1e-9) and np.all(phase[:n] == 0)
    assert phase[n:].tolist() == list(range(25))


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_mrmc_robot_exits_on_signal_and_leaves_a_readable_rrd(tmp_path, tcp_port, signum, wait_for_robot_states):
    rrd = tmp_path / "cli.rrd"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "robot", "--endpoint", "standin", "--record", str(rrd),
         "--listen", loopback_endpoint(tcp_port), "--json"],
        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        # Connect as teleop does and wait for the daemon's state broadcast: it is ticking.
        ticking = wait_for_robot_states(proc, loopback_endpoint(tcp_port), 25)
        assert ticking >= 25, proc.stderr.read() if proc.poll() is not None else "no states"
        t_sig = time.monotonic()
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=5)
        elapsed = time.monotonic() - t_sig
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert elapsed < 2.0
    summary = json.loads(out)  # exactly one JSON object on stdout
    assert {"ticks", "overruns", "corrected_ticks", "rejected", "distance_m"} <= set(summary)
    assert summary["ticks"] >= 25 and summary["rejected"] == 0 and summary["corrected_ticks"] == 0
    log = RrdLog.load(rrd)
    assert len(log.series("robot/flags")) == summary["ticks"]


def test_daemon_drives_the_simulated_nao(tmp_path, daemon_config):
    pytest.importorskip("sim_bridge.sim_endpoint")
    config = dataclasses.replace(daemon_config, endpoint=EndpointConfig("sim", {"seed": 0}))
    rrd = tmp_path / "sim.rrd"
    summary = run_daemon(config, seconds=1.0, record_path=rrd)
    assert summary.ticks == 50 and summary.endpoint == "sim"
    assert summary.distance_m is not None and not summary.fallen
    log = RrdLog.load(rrd)
    command = log.series("robot/action/command").values
    measured = log.series("robot/joints/measured").values
    knee = JOINT_INDEX["LKneePitch"]
    # The PyBullet Nao follows the playback (measured lags the command by about a tick).
    assert np.max(np.abs(measured[-10:, knee] - command[-10:, knee])) < 0.1
    acc = log.series("robot/sensors/raw").values[:, 2]
    assert np.all(acc < -8.0)  # upright: AccZ ~ -g


def test_lost_endpoint_ends_the_run_with_a_summary(tmp_path, daemon_config):
    config = dataclasses.replace(daemon_config, endpoint=EndpointConfig("standin", {"lost_after_ticks": 30}))
    rrd = tmp_path / "lost.rrd"
    summary = run_daemon(config, seconds=2.0, record_path=rrd)
    assert summary.ticks == 30 and "lost after 30 ticks" in summary.endpoint_error
    assert summary.to_json()["endpoint_error"] == summary.endpoint_error
    assert len(RrdLog.load(rrd).series("robot/flags")) == 30  # the log is complete up to the loss


def test_autonomous_policy_corrects_when_no_teacher(tmp_path, daemon_config):
    from robot_side.mc.correction import save_policy
    from robot_side.walk.policies import hand_tuned_linear

    policy = tmp_path / "lin.policy.npz"
    save_policy(hand_tuned_linear(roll_gain=0.0, pitch_gain=0.0, roll_offset_rad=(0.03, -0.03)), policy,
                {"made_by": "test"})
    rrd = tmp_path / "auto.rrd"
    summary = run_daemon(daemon_config, seconds=1.2, record_path=rrd, policy_path=policy)
    assert summary.autonomous_ticks >= 2 and summary.corrected_ticks == 0
    log = RrdLog.load(rrd)
    flags = log.series("robot/flags").values
    by_policy = flags[:, FLAG_SERIES.index("policy")] == 1.0
    assert by_policy.sum() == summary.autonomous_ticks
    assert np.all(flags[by_policy, FLAG_SERIES.index("applied")] == 1.0)
    deltas = log.series("robot/correction/joint_deltas").values
    assert np.allclose(deltas[by_policy, JOINT_INDEX["LHipRoll"]], 0.03, atol=1e-6)
    assert np.allclose(deltas[by_policy, JOINT_INDEX["RAnkleRoll"]], 0.03, atol=1e-6)  # -(-0.03)
    assert np.all(deltas[~by_policy] == 0.0)


def test_task_space_teacher_moves_the_feet(tmp_path, daemon_config, teacher, tcp_port):
    from robot_side.walk.task_space import feet_positions

    config = dataclasses.replace(
        daemon_config, zenoh=ZenohConfig("mrmc", "testbot", (), (loopback_endpoint(tcp_port),)),
        correction=dataclasses.replace(daemon_config.correction, space="task"))
    offsets = (0.01, 0.0, 0.0, -0.01)

    def stream():
        deadline = time.monotonic() + 5.0
        while not teacher.states and time.monotonic() < deadline:
            time.sleep(0.01)
        for seq in range(600):
            teacher.pub.put(wire.encode_correction(wire.CorrectionSample(
                seq, time.monotonic_ns(), 7, offsets, 0, True, wire.CorrectionSpace.TASK)))
            time.sleep(0.001)

    thread = threading.Thread(target=stream)
    thread.start()
    rrd = tmp_path / "task.rrd"
    try:
        summary = run_daemon(config, seconds=1.0, record_path=rrd)
    finally:
        thread.join()
    assert summary.corrected_ticks > 5 and summary.rejected == 0
    log = RrdLog.load(rrd)
    intervening = log.series("robot/flags").values[:, INTERVENING] == 1.0
    model = log.series("robot/action/model").values[intervening]
    deltas = log.series("robot/correction/joint_deltas").values[intervening]
    left0, right0 = feet_positions(model[-1])
    left1, right1 = feet_positions(model[-1] + deltas[-1])
    assert left1 - left0 == pytest.approx([0.01, 0.0, 0.0], abs=1e-6)
    assert right1 - right0 == pytest.approx([0.0, -0.01, 0.0], abs=1e-6)


def test_sigkilled_teleop_process_stops_intervening_within_100_ms(tmp_path, daemon_config, tcp_port):
    pytest.importorskip("teleop.cli")
    DAEMON_S = 7  # noqa: N806 - start-up (<= 5 s) + 1.2 s streaming + over a second after the kill
    env = dict(os.environ, PYTHONPATH=str(REPO))
    procs = []

    def teacher_process():
        proc = subprocess.Popen(
            [sys.executable, "-m", "tools.cli", "teleop", "--device", "scripted", "--script", "sine",
             "--robot", "testbot", "--connect", loopback_endpoint(tcp_port), "--view", "none"],
            cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )
        procs.append(proc)
        # Kill it a while after it started streaming (its start-up takes seconds on a busy machine).
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and proc.poll() is None:
            if "profile" in proc.stderr.readline():  # "teleop: scripted -> <key> at 1000 Hz, profile ..."
                break
        time.sleep(1.2)
        proc.kill()  # SIGKILL: no goodbye, the stream just stops
        proc.wait()

    thread = threading.Thread(target=teacher_process)
    thread.start()
    rrd = tmp_path / "killed.rrd"
    try:
        summary = run_daemon(daemon_config, seconds=DAEMON_S, record_path=rrd)
    finally:
        thread.join()
        for p in procs:
            if p.poll() is None:
                p.kill()
    assert summary.intervening_ticks > 5, f"the scripted teacher never held the deadman: {summary.intake}"
    log = RrdLog.load(rrd)
    teacher = log.series("teacher/samples", index="teacher_time")
    assert teacher.values[-1, -1] == 1.0  # the deadman was held when the process died
    last_recv = teacher.index.max()
    flags = log.series("robot/flags", index="time")
    intervening = flags.values[:, INTERVENING] == 1.0
    after = flags.index > last_recv + 100_000_000
    assert after.sum() > 20
    assert not intervening[after].any()
    applied = log.series("robot/correction/applied", index="time").values
    assert np.all(applied[after] == 0.0)
    assert intervening[(flags.index > last_recv - 40_000_000) & (flags.index <= last_recv)].all()
    phase = log.series("robot/walk/phase").values[:, 0]
    # The robot keeps walking on its model: the phase advances every tick, before and after.
    assert len(phase) == DAEMON_S * 50 and np.all(np.diff(phase) % standing_cycle().length == 1)


def test_after_the_estop_wait_the_walk_starts_by_the_approach(daemon_config):
    """Heartbeat mode holds the crouch until an E-stop endpoint checks in; the walk then starts
    from the crouch by the in-step approach, with the state's flags saying why nothing applies."""
    from robot_side.daemon import RobotDaemon

    config = dataclasses.replace(
        daemon_config, walk=dataclasses.replace(daemon_config.walk, cycle="default"),
        safety=dataclasses.replace(daemon_config.safety, estop_heartbeat_ms=60000.0))
    states: list[wire.RobotState] = []
    with RobotDaemon(config) as daemon:
        daemon.session.declare_subscriber(daemon.keys.state, lambda s: states.append(wire.decode_state(
            s.payload.to_bytes())))
        for _ in range(30):
            daemon.tick()
        assert daemon.last_stop.waiting and daemon.start_posture.ways == []
        daemon.estop.feed_checkin(wire.encode_checkin(wire.EstopCheckin(0, time.monotonic_ns(), 42)))
        while not daemon.start_posture.ways and daemon.tick_index < 400:
            daemon.tick()
        time.sleep(0.2)
    (approach,) = daemon.start_posture.ways
    # From the crouch: its legs 0.47 rad from the walk's start (beyond [safety] start_tolerance_rad).
    assert approach["tick"] > 30 and approach["max_leg_delta_rad"] > config.safety.start_tolerance_rad
    waiting = [s for s in states if s.waiting_estop]
    approaching = [s for s in states if s.approaching]
    assert waiting and approaching and not any(s.waiting_estop and s.approaching for s in states)
    assert all(not s.intervening for s in waiting + approaching)
