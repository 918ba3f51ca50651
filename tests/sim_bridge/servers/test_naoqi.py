"""The simulated Nao's NAOqi services over real libqi on loopback: keys, shapes, units, order, timing."""

import socket
import time

import numpy as np
import pytest

qi = pytest.importorskip("qi")

from robot_side.endpoints.protocol import (
    ACCELEROMETER_KEYS,
    FSR_KEYS,
    GYROSCOPE_KEYS,
    JOINT_POSITION_KEYS,
    TORSO_ANGLE_KEYS,
)
from robot_side.nao_model.body import (
    BODY_JOINT_NAMES,
    JOINT_INDEX,
    MAX_VELOCITY_RADPS,
    TOTAL_MASS_KG,
)
from sim_bridge.servers.naoqi import NaoqiSimServer, connect_session


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def served():
    """One in-process server (its own stepping thread) and a client session to it."""
    with NaoqiSimServer(port=_free_port()) as server:
        deadline = time.monotonic() + 5.0
        while server.ticks < 25 and time.monotonic() < deadline:  # past the spawn's first half second
            time.sleep(0.02)
        session = connect_session(server.url, services=("ALMemory", "ALMotion", "DCM"))
        try:
            yield server, session
        finally:
            session.close()


def test_get_list_data_answers_real_keys_in_naoqi_units(served):
    _, session = served
    memory = session.service("ALMemory")
    keys = list(ACCELEROMETER_KEYS + GYROSCOPE_KEYS + TORSO_ANGLE_KEYS + FSR_KEYS + JOINT_POSITION_KEYS)
    values = memory.getListData(keys)
    assert isinstance(values, list) and len(values) == len(keys)
    assert all(isinstance(v, float) for v in values)
    acc = np.array(values[0:3])
    # Standing upright: gravity on -Z in m/s^2 (not V2 counts, not g).
    assert abs(np.linalg.norm(acc) - 9.81) < 0.5 and acc[2] < -9.0
    angles = np.array(values[6:8])
    assert np.all(np.abs(angles) < 0.1)  # rad, upright
    fsr = np.array(values[8:16])
    assert np.all(fsr >= 0.0) and abs(fsr.sum() - TOTAL_MASS_KG) < 1.5  # kg: the whole robot on its feet
    q = np.array(values[16:])
    assert abs(q[JOINT_INDEX["LKneePitch"]] - 0.9) < 0.1 and abs(q[JOINT_INDEX["HeadYaw"]]) < 0.05
    with pytest.raises(RuntimeError, match="not found"):
        memory.getData("Device/SubDeviceList/NoSuchJoint/Position/Sensor/Value")


def test_get_angles_body_is_a_float_list_in_naoqi_joint_order(served):
    _, session = served
    motion, memory = session.service("ALMotion"), session.service("ALMemory")
    assert tuple(motion.getBodyNames("Body")) == BODY_JOINT_NAMES
    assert tuple(motion.getBodyNames("LLeg")) == BODY_JOINT_NAMES[8:14]
    q = motion.getAngles("Body", True)
    assert isinstance(q, list) and len(q) == 26 and all(isinstance(v, float) for v in q)
    by_key = memory.getListData(list(JOINT_POSITION_KEYS))
    assert np.allclose(q, by_key, atol=0.02)  # the same order as the per-joint keys
    assert np.allclose(motion.getAngles("RLeg", True), np.array(q)[14:20], atol=0.02)
    assert abs(q[JOINT_INDEX["RKneePitch"]] - 0.9) < 0.1 and abs(q[JOINT_INDEX["RShoulderPitch"]] - 1.4) < 0.1


def test_set_angles_moves_at_the_fraction_of_max_speed_without_blocking(served):
    _, session = served
    motion = session.service("ALMotion")
    j = JOINT_INDEX["LShoulderPitch"]
    start = motion.getAngles("LShoulderPitch", False)[0]
    goal = start - 1.0
    t0 = time.perf_counter()
    motion.setAngles("LShoulderPitch", goal, 0.1)
    assert time.perf_counter() - t0 < 0.1  # returns at once, the motion goes on
    time.sleep(0.5)
    moved = start - motion.getAngles("LShoulderPitch", False)[0]
    expected = 0.1 * MAX_VELOCITY_RADPS[j] * 0.5
    assert 0.4 * expected < moved < 1.6 * expected  # (a loaded CI machine makes ticks late)
    time.sleep(1.2)
    assert abs(motion.getAngles("LShoulderPitch", True)[0] - goal) < 0.1  # the sensor follows
    motion.setAngles(["LShoulderPitch"], [start], 1.0)


def test_stiffnesses_are_set_read_and_published_as_hardness(served):
    _, session = served
    motion, memory = session.service("ALMotion"), session.service("ALMemory")
    motion.setStiffnesses("LArm", 0.3)
    assert np.allclose(motion.getStiffnesses("LArm"), 0.3)
    assert np.allclose(motion.getStiffnesses("RArm"), 1.0)
    time.sleep(0.06)
    assert abs(memory.getData("Device/SubDeviceList/LElbowRoll/Hardness/Actuator/Value") - 0.3) < 1e-6
    motion.setStiffnesses(["LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll", "LWristYaw", "LHand"],
                          [1.0] * 6)
    assert np.allclose(motion.getStiffnesses("Body"), 1.0)


def test_dcm_timed_commands_interpolate_to_their_time(served):
    _, session = served
    dcm, memory = session.service("DCM"), session.service("ALMemory")
    assert abs(dcm.getTime(0) - memory.getData("DCM/Time")) < 100  # one clock, ms
    dcm.createAlias(["head", ["Device/SubDeviceList/HeadYaw/Position/Actuator/Value",
                              "Device/SubDeviceList/HeadPitch/Position/Actuator/Value"]])
    actuator = "Device/SubDeviceList/HeadYaw/Position/Actuator/Value"
    start = memory.getData(actuator)
    t = dcm.getTime(600)
    dcm.setAlias(["head", "ClearAll", "time-separate", 0, [t], [[start + 0.6], [0.0]]])
    time.sleep(0.3)
    mid = memory.getData(actuator) - start
    assert 0.15 < mid < 0.45  # half way in time, about half way in angle
    time.sleep(0.45)
    assert abs(memory.getData(actuator) - (start + 0.6)) < 1e-3
    # "time-mixed": per key a list of [value, time].
    t = dcm.getTime(100)
    dcm.setAlias(["head", "ClearAll", "time-mixed", [[[start, t]], [[0.0, t]]]])
    time.sleep(0.3)
    assert abs(memory.getData(actuator) - start) < 1e-3
    with pytest.raises(RuntimeError, match="alias"):
        dcm.setAlias(["no_such_alias", "ClearAll", "time-mixed", []])
