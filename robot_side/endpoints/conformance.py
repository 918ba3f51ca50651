"""``check_endpoint``: the conformance checker every ``RobotEndpoint`` must pass.

Like Gymnasium's ``check_env``: it drives a fresh endpoint through a short session and
raises ``AssertionError`` naming the first broken promise.
"""

from __future__ import annotations

import time

import numpy as np

from robot_side.endpoints.protocol import (
    GroundTruth,
    GroundTruthSource,
    RobotEndpoint,
    SensorFrame,
    SteppedEndpoint,
)
from robot_side.nao_model.body import BODY_JOINT_NAMES, JOINT_INDEX, LOWER_RAD, UPPER_RAD


def _check_frame(frame: SensorFrame, previous_t_ns: int | None) -> None:
    assert isinstance(frame, SensorFrame), f"read_sensors returned {type(frame).__name__}"
    shapes = {
        "accelerometer_mps2": (3,),
        "gyroscope_radps": (3,),
        "torso_angle_rad": (2,),
        "joint_positions_rad": (len(BODY_JOINT_NAMES),),
        "fsr_kg": (8,),
    }
    for name, shape in shapes.items():
        value = np.asarray(getattr(frame, name))
        assert value.shape == shape, f"{name} has shape {value.shape}, expected {shape}"
        assert np.all(np.isfinite(value)), f"{name} is not finite: {value}"
    # A robot at rest or walking feels gravity: |acc| within 0.3 g .. 3 g.
    g = float(np.linalg.norm(frame.accelerometer_mps2))
    assert 3.0 < g < 30.0, f"accelerometer magnitude {g:.2f} m/s^2 is not a robot under gravity"
    assert np.all(np.asarray(frame.fsr_kg) >= 0.0), "FSR readings must be non-negative kg"
    q = np.asarray(frame.joint_positions_rad)
    slack = 0.2
    assert np.all(q >= LOWER_RAD - slack) and np.all(q <= UPPER_RAD + slack), "joint outside limits"
    if previous_t_ns is not None:
        assert frame.t_mono_ns >= previous_t_ns, "t_mono_ns went backwards"


def check_endpoint(endpoint: RobotEndpoint, *, ticks: int = 50) -> None:
    """Run ``ticks`` control periods on ``endpoint`` and check every promise of the protocol.

    Checks: joint names and order, period, frame shapes/units/finiteness, that a command
    moves the commanded joint, that HipYawPitch stays mirrored, optional abilities'
    types, and that leaving the context releases the endpoint (it can be entered again).
    """
    assert isinstance(endpoint, RobotEndpoint), "does not implement RobotEndpoint"
    assert tuple(endpoint.joint_names) == BODY_JOINT_NAMES, "joint_names must be NAOqi Body order"
    assert 0.001 <= endpoint.period_s <= 0.1, f"period_s {endpoint.period_s} is implausible"
    stepped = isinstance(endpoint, SteppedEndpoint)
    with endpoint as ep:
        frame = ep.read_sensors()
        _check_frame(frame, None)
        target = np.array(frame.joint_positions_rad, dtype=float)
        arm = JOINT_INDEX["LShoulderPitch"]
        start = float(target[arm])
        goal = float(np.clip(start + 0.3, LOWER_RAD[arm], UPPER_RAD[arm]))
        target[arm] = goal
        # A command for the right HipYawPitch that disagrees with the left must be mirrored.
        target[JOINT_INDEX["RHipYawPitch"]] = target[JOINT_INDEX["LHipYawPitch"]] + 0.2
        last_t = frame.t_mono_ns
        for _ in range(ticks):
            ep.command_joints(target)
            if stepped:
                ep.step_tick()
            else:
                time.sleep(ep.period_s)
            frame = ep.read_sensors()
            _check_frame(frame, last_t)
            last_t = frame.t_mono_ns
        moved = float(frame.joint_positions_rad[arm])
        assert abs(moved - goal) < abs(start - goal) * 0.5 + 0.02, (
            f"LShoulderPitch did not follow its command: start {start:.3f}, goal {goal:.3f}, now {moved:.3f}"
        )
        q = frame.joint_positions_rad
        hyp = abs(q[JOINT_INDEX["LHipYawPitch"]] - q[JOINT_INDEX["RHipYawPitch"]])
        assert hyp < 0.05, f"HipYawPitch not mirrored: L-R differ by {hyp:.3f} rad"
        if isinstance(ep, GroundTruthSource):
            truth = ep.ground_truth()
            assert isinstance(truth, GroundTruth), "ground_truth must return GroundTruth"
            assert np.asarray(truth.base_position_m).shape == (3,)
            assert np.isfinite(truth.distance_walked_m)
    # Released endpoints can be entered again (stiffness on, off, on).
    with endpoint as ep:
        _check_frame(ep.read_sensors(), None)
