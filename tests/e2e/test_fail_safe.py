"""Every failure ends in the safe posture, then a summary that names it and its exit code.

Sensor faults are checked at the endpoint boundary; the end-to-end case runs `mrmc robot`
against `mrmc sim naoqi`, whose ALMemory serves NaN (or None) for an IMU key on request.
"""

import dataclasses
import importlib.util
import json
import math
import threading
import time

import numpy as np
import pytest
import zenoh

from robot_side.link import wire
from robot_side.config import SafetyConfig
from robot_side.daemon import run_daemon
from robot_side.endpoints.protocol import SensorFrame
from robot_side.safety.failure import EXIT_CODES
from robot_side.safety.limits import FallDetector, safe_posture
from robot_side.safety.sensor_faults import SensorFaultError, SensorFaultMonitor, frame_faults
from robot_side.endpoints.standin import StandInEndpoint
from robot_side.link.transport import Keys, make_config

requires_qi = pytest.mark.skipif(importlib.util.find_spec("qi") is None, reason="qi (mrmc[naoqi]) is not installed")
ANGLE_Y_KEY = "Device/SubDeviceList/InertialSensor/AngleY/Sensor/Value"
KNEE_KEY = "Device/SubDeviceList/LKneePitch/Position/Sensor/Value"


def _frame(**changes) -> SensorFrame:
    base = SensorFrame(0, np.array([0.0, 0.0, -9.81]), np.zeros(3), np.zeros(2), np.zeros(26), np.ones(8))
    return dataclasses.replace(base, **changes)


def test_frame_faults_by_kind_and_field():
    assert frame_faults(_frame()) == ()
    assert frame_faults(_frame(torso_angle_rad=np.array([0.0, math.nan]))) == ("non_finite:torso_angle_rad",)
    assert frame_faults(_frame(gyroscope_radps=np.array([0.0, math.inf, 0.0]))) == ("non_finite:gyroscope_radps",)
    assert frame_faults(_frame(fsr_kg=np.ones(7))) == ("shape:fsr_kg",)
    missing = _frame(joint_positions_rad=np.full(26, math.nan), missing_keys=(KNEE_KEY,))
    assert frame_faults(missing) == ("missing:joint_positions_rad",)


def test_unknown_tilt_counts_toward_a_fall_never_as_upright():
    fall = FallDetector(fall_angle_rad=0.7, debounce_ticks=3)
    assert not fall.update(np.array([math.nan, 0.0]), 0) and not fall.update(np.array([0.0, math.nan]), 1)
    assert fall.update(np.array([math.nan, math.nan]), 2) and fall.fell_at_tick == 2
    assert fall.unknown_tilt_ticks == 3
    upright = FallDetector(fall_angle_rad=0.7, debounce_ticks=3)
    for k in range(10):
        assert not upright.update(np.array([0.1, -0.1]), k)


def test_fault_monitor_raises_after_n_in_a_row_and_counts_by_kind():
    monitor = SensorFaultMonitor(limit_in_row=3)
    bad = _frame(torso_angle_rad=np.array([math.nan, 0.0]))
    monitor.check(bad, 0)
    monitor.check(bad, 1)
    monitor.check(_frame(), 2)  # a valid frame ends the run of faults
    monitor.check(bad, 3)
    monitor.check(bad, 4)
    with pytest.raises(SensorFaultError, match=r"3 faulty sensor frames in a row up to tick 5 \(non_finite:torso_angle_rad\)"):
        monitor.check(bad, 5)
    assert monitor.counts == {"non_finite:torso_angle_rad": 5} and monitor.faulty_frames == 5


class _Misbehaving(StandInEndpoint):
    """The stand-in robot with one scripted misbehaviour from tick ``at`` on."""

    def __init__(self, *, at: int, what: str, ticks: int = 10**9) -> None:
        super().__init__()
        self.at, self.what, self.until, self.reads = at, what, at + ticks, 0
        self.commands: list[np.ndarray] = []

    def read_sensors(self) -> SensorFrame:
        frame = super().read_sensors()
        k = self.reads
        self.reads += 1
        if not self.at <= k < self.until:
            return frame
        if self.what == "nan_tilt":
            return dataclasses.replace(frame, torso_angle_rad=np.array([math.nan, math.nan]))
        if self.what == "raise":
            raise ZeroDivisionError("a bug in the tick")
        if self.what == "slow":
            time.sleep(0.05)  # 2.5 periods: every tick overruns
        return frame

    def command_joints(self, targets_rad: np.ndarray) -> None:
        self.commands.append(np.asarray(targets_rad, dtype=float).copy())
        super().command_joints(targets_rad)


def _states(port: int, keys: Keys):
    states = []
    session = zenoh.open(make_config(connect=[f"tcp/127.0.0.1:{port}"]))
    sub = session.declare_subscriber(keys.state, lambda s: states.append(s.payload.to_bytes()))
    return session, sub, states


def _run(config, endpoint, seconds=3.0):
    return run_daemon(config, seconds=seconds, endpoint=endpoint)


def test_nan_imu_for_n_frames_ends_in_the_crouch_with_exit_code_4(daemon_config, tcp_port):
    config = dataclasses.replace(daemon_config, safety=SafetyConfig(max_sensor_faults_in_row=5,
                                                                    fall_debounce_ticks=500))
    ep = _Misbehaving(at=100, what="nan_tilt")
    keys = Keys(config.zenoh.prefix, config.zenoh.robot)
    summary_box = []
    thread = threading.Thread(target=lambda: summary_box.append(_run(config, ep)))
    thread.start()
    time.sleep(0.3)
    session, sub, states = _states(tcp_port, keys)
    thread.join()
    sub.undeclare()
    session.close()
    s = summary_box[0]
    assert s.failure is not None and s.failure.kind == "sensor_fault" and s.exit_code == EXIT_CODES["sensor_fault"] == 4
    assert s.ticks == 104 and s.failure.tick == 104  # the fifth faulty frame in a row (tick 104) ends it
    assert "non_finite:torso_angle_rad" in s.failure.detail
    assert s.sensor_faults == {"non_finite:torso_angle_rad": 5} and s.sensor_faulty_frames == 5
    # The safe posture first: the crouch, reached at the joint-speed limit before release.
    assert s.safe_posture is not None and s.safe_posture.how == "crouch" and s.safe_posture.reached
    assert np.allclose(ep.commands[-1], safe_posture(), atol=1e-3)
    out = s.to_json()
    assert out["failure"]["exit_code"] == 4 and json.dumps(out)
    # Every broadcast state decoded (no NaN reached the wire), none intervening on a faulty tick.
    decoded = [wire.decode_state(b) for b in states]
    assert len(decoded) > 50 and decoded[-1].tick == 103
    assert all(math.isfinite(v) for st in decoded for v in st.sensors)
    assert not any(st.intervening for st in decoded if st.tick >= 100)


def test_exception_in_a_tick_ends_in_the_crouch_with_exit_code_5(daemon_config):
    ep = _Misbehaving(at=10, what="raise")
    s = _run(daemon_config, ep)
    assert s.failure.kind == "tick_error" and s.exit_code == 5 and s.ticks == 10
    assert "ZeroDivisionError: a bug in the tick" in s.failure.detail
    assert s.safe_posture.how == "crouch" and s.safe_posture.reached
    assert np.allclose(ep.commands[-1], safe_posture(), atol=1e-3)


def test_n_overruns_in_a_row_end_in_the_crouch_with_exit_code_6(daemon_config):
    config = dataclasses.replace(daemon_config, safety=SafetyConfig(max_overruns_in_row=4))
    ep = _Misbehaving(at=10, what="slow")
    s = _run(config, ep)
    assert s.failure.kind == "overruns" and s.exit_code == 6
    assert s.overruns >= 4 and s.ticks <= 16
    assert s.safe_posture.how == "crouch" and s.safe_posture.reached


def test_a_few_slow_ticks_are_not_a_failure(daemon_config):
    config = dataclasses.replace(daemon_config, safety=SafetyConfig(max_overruns_in_row=4))
    ep = _Misbehaving(at=10, what="slow", ticks=2)
    s = _run(config, ep, seconds=1.0)
    assert s.failure is None and s.exit_code == 0 and s.ticks == 50 and s.overruns >= 1


@requires_qi
@pytest.mark.parametrize(("key", "kind", "fault"), [
    (ANGLE_Y_KEY, "nan", "non_finite:torso_angle_rad"),
    (KNEE_KEY, "none", "missing:joint_positions_rad"),
], ids=["nan-imu", "missing-joint"])
def test_naoqi_sensor_fault_rests_the_nao_and_exits_4(key, kind, fault, naoqi_daemon):
    daemon, truth = naoqi_daemon(25)
    truth.injectSensorFault(key, kind, 5.0)
    out, err = daemon.communicate(timeout=30)
    rested = "ALMotion.rest" in truth.firstCallTimes()
    assert daemon.returncode == 4, err[-3000:]
    summary = json.loads(out)
    assert summary["failure"]["kind"] == "sensor_fault" and fault in summary["failure"]["detail"]
    assert summary["sensor_faults"] == {fault: 5}
    assert summary["safe_posture"]["how"] == "rest" and summary["safe_posture"]["reached"] and rested
    assert "Traceback" not in err
