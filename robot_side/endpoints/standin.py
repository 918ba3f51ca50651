"""A stand-in robot: first-order joints and a toy tilt model, for tests and for running the
daemon without PyBullet.

It is not a physics model. Joints follow their targets with a first-order lag under each
joint's velocity limit. The torso tilt follows the mean hip roll / hip pitch (measured)
away from a reference posture through a first-order lag, plus an optional push that tests
use to make it fall; the accelerometer reads gravity in that tilted torso frame, so a
controller sees the same signs as on a Nao (leaning forward -> +AccX, +AngleY).
"""

from __future__ import annotations

import math
import time

import numpy as np

from robot_side.endpoints.protocol import (
    STANDARD_GRAVITY_MPS2,
    EndpointError,
    GroundTruth,
    SensorFrame,
)
from robot_side.nao_model.body import (
    BODY_JOINT_NAMES,
    JOINT_INDEX,
    MAX_VELOCITY_RADPS,
    THIGH_LENGTH_M,
    TIBIA_LENGTH_M,
    TOTAL_MASS_KG,
    clamp_to_limits,
)
from robot_side.safety.limits import safe_posture

_L_HIP_ROLL, _R_HIP_ROLL = JOINT_INDEX["LHipRoll"], JOINT_INDEX["RHipRoll"]
_L_HIP_PITCH, _R_HIP_PITCH = JOINT_INDEX["LHipPitch"], JOINT_INDEX["RHipPitch"]
START_POSTURES = ("standing", "crouched", "lying")


def standing_posture() -> np.ndarray:
    """A slight crouch, the posture a Nao walks from."""
    q = np.zeros(len(BODY_JOINT_NAMES))
    for side in "LR":
        q[JOINT_INDEX[f"{side}HipPitch"]] = -0.45
        q[JOINT_INDEX[f"{side}KneePitch"]] = 0.9
        q[JOINT_INDEX[f"{side}AnklePitch"]] = -0.45
        q[JOINT_INDEX[f"{side}ShoulderPitch"]] = 1.4
    q[JOINT_INDEX["LElbowRoll"]] = -0.4
    q[JOINT_INDEX["RElbowRoll"]] = 0.4
    return clamp_to_limits(q)


class StandInEndpoint:
    """RobotEndpoint + SteppedEndpoint + GroundTruthSource with toy dynamics (see module doc)."""

    joint_names = BODY_JOINT_NAMES

    def __init__(
        self,
        *,
        period_s: float = 0.02,
        joint_time_constant_s: float = 0.03,
        tilt_gain: float = 0.5,
        tilt_time_constant_s: float = 0.1,
        fall_angle_rad: float = 0.8,
        stride_gain: float = 0.5,
        push_roll_rad: float = 0.0,
        push_pitch_rad: float = 0.0,
        push_after_ticks: int | None = None,
        lost_after_ticks: int | None = None,
        start: str = "standing",
    ) -> None:
        if not 0.001 <= period_s <= 0.1:
            raise ValueError(f"period_s must be in 0.001..0.1, got {period_s}")
        self.period_s = float(period_s)
        self.joint_time_constant_s = float(joint_time_constant_s)
        self.tilt_gain = float(tilt_gain)
        self.tilt_time_constant_s = float(tilt_time_constant_s)
        self.fall_angle_rad = float(fall_angle_rad)
        self.stride_gain = float(stride_gain)
        # A scheduled shove (config-drivable, for fall tests): applied once after that many ticks.
        self._scheduled_push = (float(push_roll_rad), float(push_pitch_rad))
        self.push_after_ticks = push_after_ticks
        # Simulates a robot that goes away (read_sensors raises EndpointError) after that many ticks.
        self.lost_after_ticks = lost_after_ticks
        # How the robot is found when entered: "standing" (the default), "crouched" (as a
        # rest() leaves a Nao) or "lying" on its side (fallen).
        if start not in START_POSTURES:
            raise ValueError(f"start = {start!r}: allowed values are {', '.join(START_POSTURES)}")
        self.start = start
        self._entered = False
        self._reset_state()

    def _reset_state(self) -> None:
        self._q = safe_posture() if self.start == "crouched" else standing_posture()
        self._target = self._q.copy()
        self._reference = self._q.copy()
        self._tilt = np.array([math.pi / 2, 0.0]) if self.start == "lying" else np.zeros(2)  # roll, pitch (rad)
        self._tilt_rate = np.zeros(2)
        self._push = np.zeros(2)
        self._distance_m = 0.0
        self._fallen = self.start == "lying"
        self._last_stride = self._stride_angle()
        self._ticks = 0

    def __enter__(self) -> StandInEndpoint:
        # Entering stiffens the joints: the stand-in starts (again) from its standing posture.
        self._reset_state()
        self._entered = True
        return self

    def __exit__(self, *exc: object) -> None:
        self._entered = False

    def _require_entered(self) -> None:
        if not self._entered:
            raise EndpointError("StandInEndpoint used outside its 'with' block")

    def _stride_angle(self) -> float:
        return float(self._q[_L_HIP_PITCH] - self._q[_R_HIP_PITCH])

    def push(self, roll_rad: float = 0.0, pitch_rad: float = 0.0) -> None:
        """Add a lasting tilt offset (a shove); tests use it to make the robot fall."""
        self._push += (roll_rad, pitch_rad)

    def read_sensors(self) -> SensorFrame:
        self._require_entered()
        if self.lost_after_ticks is not None and self._ticks >= self.lost_after_ticks:
            raise EndpointError(f"stand-in robot lost after {self._ticks} ticks (lost_after_ticks)")
        roll, pitch = self._tilt
        g = STANDARD_GRAVITY_MPS2
        # Gravity in the torso frame for roll about x then pitch about y (Nao reads -g on z upright).
        acc = np.array([
            g * math.sin(pitch),
            -g * math.cos(pitch) * math.sin(roll),
            -g * math.cos(pitch) * math.cos(roll),
        ])
        gyro = np.array([self._tilt_rate[0], self._tilt_rate[1], 0.0])
        # Weight shifts to the side the torso rolls towards (negative roll = right side down).
        share_left = float(np.clip(0.5 + roll / 0.6, 0.0, 1.0)) if not self._fallen else 0.0
        share_right = (1.0 - share_left) if not self._fallen else 0.0
        fsr = np.array([share_left] * 4 + [share_right] * 4) * TOTAL_MASS_KG / 4.0
        return SensorFrame(
            t_mono_ns=time.monotonic_ns(),
            accelerometer_mps2=acc,
            gyroscope_radps=gyro,
            torso_angle_rad=self._tilt.copy(),
            joint_positions_rad=self._q.copy(),
            fsr_kg=fsr,
        )

    def command_joints(self, targets_rad: np.ndarray) -> None:
        self._require_entered()
        t = np.asarray(targets_rad, dtype=float)
        if t.shape != (len(BODY_JOINT_NAMES),) or not np.all(np.isfinite(t)):
            raise EndpointError(f"joint targets must be finite with shape (26,), got {t.shape}")
        self._target = clamp_to_limits(t)

    def step_tick(self) -> None:
        self._require_entered()
        dt = self.period_s
        alpha = 1.0 - math.exp(-dt / self.joint_time_constant_s) if self.joint_time_constant_s > 0 else 1.0
        step = np.clip((self._target - self._q) * alpha, -MAX_VELOCITY_RADPS * dt, MAX_VELOCITY_RADPS * dt)
        self._q = clamp_to_limits(self._q + step)
        mean_roll = 0.5 * (self._q[_L_HIP_ROLL] + self._q[_R_HIP_ROLL])
        mean_pitch = 0.5 * (self._q[_L_HIP_PITCH] + self._q[_R_HIP_PITCH])
        ref_roll = 0.5 * (self._reference[_L_HIP_ROLL] + self._reference[_R_HIP_ROLL])
        ref_pitch = 0.5 * (self._reference[_L_HIP_PITCH] + self._reference[_R_HIP_PITCH])
        # Hips rolled left (+) tip the torso right (-); hips flexed (-) lean it forward (+).
        goal = np.array([-(mean_roll - ref_roll), -(mean_pitch - ref_pitch)]) * self.tilt_gain + self._push
        if self._fallen:
            goal = np.sign(self._tilt + 1e-9) * (math.pi / 2)
        beta = 1.0 - math.exp(-dt / self.tilt_time_constant_s)
        new_tilt = self._tilt + (goal - self._tilt) * beta
        self._tilt_rate = (new_tilt - self._tilt) / dt
        self._tilt = new_tilt
        if np.max(np.abs(self._tilt)) > self.fall_angle_rad:
            self._fallen = True
        stride = self._stride_angle()
        if not self._fallen:
            # Toy progress: each swing of the legs' pitch difference moves the robot forward.
            self._distance_m += self.stride_gain * abs(stride - self._last_stride) * (THIGH_LENGTH_M + TIBIA_LENGTH_M) / 2
        self._last_stride = stride
        self._ticks += 1
        if self.push_after_ticks is not None and self._ticks == self.push_after_ticks:
            self.push(*self._scheduled_push)

    def ground_truth(self) -> GroundTruth:
        self._require_entered()
        height = 0.33 if not self._fallen else 0.1
        rpy = np.array([self._tilt[0], self._tilt[1], 0.0])
        base = np.array([self._distance_m, 0.0, height])
        return GroundTruth(
            base_position_m=base,
            base_rpy_rad=rpy,
            com_position_m=base - np.array([0.0, 0.0, 0.05]),
            fallen=self._fallen,
            distance_walked_m=float(self._distance_m),
        )
