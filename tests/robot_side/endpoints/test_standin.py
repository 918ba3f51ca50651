"""The stand-in endpoint passes the conformance checker and its toy tilt has the Nao's signs."""

import numpy as np
import pytest

from robot_side.endpoints.conformance import check_endpoint
from robot_side.endpoints.protocol import (
    EndpointError,
    GroundTruthSource,
    RobotEndpoint,
    SteppedEndpoint,
)
from robot_side.endpoints.table import create_endpoint
from robot_side.nao_model.body import JOINT_INDEX
from robot_side.endpoints.standin import (
    StandInEndpoint,
    standing_posture,
)


def test_passes_conformance_via_the_endpoint_table():
    ep = create_endpoint("standin", {"tilt_gain": 0.5})
    assert isinstance(ep, StandInEndpoint)
    assert isinstance(ep, RobotEndpoint) and isinstance(ep, SteppedEndpoint) and isinstance(ep, GroundTruthSource)
    check_endpoint(ep)


def _settle(ep, target, ticks=40):
    for _ in range(ticks):
        ep.command_joints(target)
        ep.step_tick()
    return ep.read_sensors()


def test_hip_flexion_leans_forward_with_gravity_consistent_accelerometer():
    with StandInEndpoint() as ep:
        target = standing_posture()
        target[JOINT_INDEX["LHipPitch"]] -= 0.3
        target[JOINT_INDEX["RHipPitch"]] -= 0.3
        frame = _settle(ep, target)
        assert frame.torso_angle_rad[1] > 0.1  # AngleY positive: leaning forward
        assert frame.accelerometer_mps2[0] > 0.5  # +AccX when leaning forward, as on a Nao
        assert np.linalg.norm(frame.accelerometer_mps2) == pytest.approx(9.80665, rel=1e-6)


def test_push_makes_it_fall_and_ground_truth_says_so():
    with StandInEndpoint() as ep:
        ep.push(roll_rad=1.2)
        frame = _settle(ep, standing_posture(), ticks=60)
        assert abs(frame.torso_angle_rad[0]) > 0.8
        assert ep.ground_truth().fallen


def test_joints_respect_velocity_limits():
    with StandInEndpoint(joint_time_constant_s=0.0) as ep:
        start = ep.read_sensors().joint_positions_rad
        target = start.copy()
        target[JOINT_INDEX["LShoulderPitch"]] -= 2.0
        ep.command_joints(target)
        ep.step_tick()
        moved = ep.read_sensors().joint_positions_rad[JOINT_INDEX["LShoulderPitch"]] - start[JOINT_INDEX["LShoulderPitch"]]
        assert moved == pytest.approx(-8.26797 * 0.02)


def test_used_outside_with_block_raises():
    with pytest.raises(EndpointError):
        StandInEndpoint().read_sensors()
