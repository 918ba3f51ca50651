"""The ``RobotEndpoint`` protocol: what the 50 Hz loop needs from any robot, real or simulated.

A controller sees only :class:`SensorFrame` (what the robot's own sensors say, in NAOqi's
units). Ground truth is a separate, optional ability (:class:`GroundTruthSource`) that
metrics and scripted teachers may read and controllers may not. Simulated endpoints that
advance time themselves implement :class:`SteppedEndpoint`; a real robot's time passes on
its own, so it has no such method.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from robot_side.nao_model.body import BODY_JOINT_NAMES

# NAOqi's ALMemory key stems for the sensors a SensorFrame carries.
ACCELEROMETER_KEYS = tuple(
    f"Device/SubDeviceList/InertialSensor/Accelerometer{a}/Sensor/Value" for a in "XYZ"
)
GYROSCOPE_KEYS = tuple(f"Device/SubDeviceList/InertialSensor/Gyroscope{a}/Sensor/Value" for a in "XYZ")
TORSO_ANGLE_KEYS = tuple(f"Device/SubDeviceList/InertialSensor/Angle{a}/Sensor/Value" for a in "XY")
FSR_NAMES = ("FrontLeft", "FrontRight", "RearLeft", "RearRight")
FSR_KEYS = tuple(
    f"Device/SubDeviceList/{foot}/FSR/{s}/Sensor/Value" for foot in ("LFoot", "RFoot") for s in FSR_NAMES
)
JOINT_POSITION_KEYS = tuple(
    f"Device/SubDeviceList/{name}/Position/Sensor/Value" for name in BODY_JOINT_NAMES
)
# Read by `mrmc robot check` (robot_side.endpoints.bringup_check), not per tick.
JOINT_TEMPERATURE_KEYS = tuple(
    f"Device/SubDeviceList/{name}/Temperature/Sensor/Value" for name in BODY_JOINT_NAMES
)
BATTERY_CHARGE_KEY = "Device/SubDeviceList/Battery/Charge/Sensor/Value"

STANDARD_GRAVITY_MPS2 = 9.80665


@dataclass(frozen=True)
class SensorFrame:
    """One tick of the robot's own sensors, in the real robot's units and frames.

    Attributes:
        t_mono_ns: monotonic time the frame was read, on the reading process's clock.
        accelerometer_mps2: (3,) InertialSensor/AccelerometerX/Y/Z, m/s^2, torso frame
            (x forward, y left, z up); standing upright reads about (0, 0, -9.81) as on a Nao.
        gyroscope_radps: (3,) InertialSensor/GyroscopeX/Y/Z, rad/s.
        torso_angle_rad: (2,) InertialSensor/AngleX (roll, right-hand about x) and AngleY
            (pitch, positive when leaning forward).
        joint_positions_rad: (26,) measured joint positions in ``BODY_JOINT_NAMES`` order.
        fsr_kg: (8,) foot pressure sensors, LFoot then RFoot, each FrontLeft, FrontRight,
            RearLeft, RearRight, in kg as NAOqi reports them.
        missing_keys: the ALMemory keys the endpoint got no value for (their values are NaN);
            ``robot_side.safety.sensor_faults`` counts them as faults.
    """

    t_mono_ns: int
    accelerometer_mps2: np.ndarray
    gyroscope_radps: np.ndarray
    torso_angle_rad: np.ndarray
    joint_positions_rad: np.ndarray
    fsr_kg: np.ndarray
    missing_keys: tuple[str, ...] = ()


@dataclass(frozen=True)
class GroundTruth:
    """What only a simulator (or a motion-capture rig) knows; never a controller input.

    Attributes:
        base_position_m: (3,) torso position in the world.
        base_rpy_rad: (3,) torso roll, pitch, yaw in the world.
        com_position_m: (3,) whole-body centre of mass.
        fallen: the torso is lower or more tilted than a standing Nao can be.
        distance_walked_m: forward progress along the walking direction since the episode began.
    """

    base_position_m: np.ndarray
    base_rpy_rad: np.ndarray
    com_position_m: np.ndarray
    fallen: bool
    distance_walked_m: float


@runtime_checkable
class RobotEndpoint(Protocol):
    """A robot the daemon can drive at 50 Hz.

    Used as a context manager: entering stiffens the joints, leaving releases them, and
    leaving happens in ``finally`` so a crash never leaves motors stiff.

    Attributes:
        joint_names: the commanded joints, always ``BODY_JOINT_NAMES``.
        period_s: the control period the endpoint expects (0.02 on a Nao V5 via ALMotion).
    """

    joint_names: tuple[str, ...]
    period_s: float

    def __enter__(self) -> RobotEndpoint: ...

    def __exit__(self, *exc: object) -> None: ...

    def read_sensors(self) -> SensorFrame:
        """Return the newest sensor frame; raises ``EndpointError`` if the robot is gone."""
        ...

    def command_joints(self, targets_rad: np.ndarray) -> None:
        """Send (26,) joint position targets in ``joint_names`` order; never blocks a tick."""
        ...


@runtime_checkable
class SteppedEndpoint(Protocol):
    """An endpoint whose time advances only when told to (a simulator)."""

    def step_tick(self) -> None:
        """Advance the world by one control period."""
        ...


@runtime_checkable
class GroundTruthSource(Protocol):
    """An endpoint that can say what really happened (for metrics and scripted teachers)."""

    def ground_truth(self) -> GroundTruth: ...


@runtime_checkable
class RestWatch(Protocol):
    """An endpoint that can tell whether something other than itself put the robot to rest
    (a guard, the robot's own software, a person at its chest button)."""

    def rested_by_other(self) -> str | None:
        """Why the robot is no longer as this endpoint left it (None: it is), read now.

        Called only when the daemon resumes after a stall, before anything is commanded; it
        may wait a bounded while for the robot's answer (a loaded machine answers late), and
        an unanswered check counts as rested (the daemon must not drive a robot it cannot see).
        """
        ...

    def leave_as_rested(self) -> None:
        """Command nothing more and release nothing on exit: another has rested the robot."""
        ...


class EndpointError(RuntimeError):
    """The robot cannot be read or commanded (lost connection, simulator gone)."""


class EndpointStalled(EndpointError):
    """Something outside the daemon rested the robot while the daemon stood still (a LoLA
    bridge whose targets stopped): the daemon must end (exit code 7), never drive it again."""


def v2_accelerometer_counts(accelerometer_mps2: np.ndarray) -> np.ndarray:
    """The Nao V2 integer accelerometer scale of the thesis: -128..127 for -2 g..+2 g."""
    counts = np.round(np.asarray(accelerometer_mps2) / (2.0 * STANDARD_GRAVITY_MPS2) * 128.0)
    return np.clip(counts, -128, 127).astype(np.int16)
