"""The engine's leg inverse kinematics for the Nao, with HipYawPitch held at 0.

With HipYawPitch = 0 each leg is: hip at (0, +-HIP_OFFSET_Y, -HIP_OFFSET_Z) in the torso frame,
HipRoll (x) then HipPitch (y) at the hip, the thigh down to KneePitch (y), the tibia down to
AnklePitch (y) then AnkleRoll (x) at the ankle, and the sole frame FOOT_HEIGHT below the ankle
(the URDF's l_sole / r_sole). The solution is closed-form: roll from the hip-ankle vector,
knee from its length, pitch from its direction, ankle joints from the wanted sole orientation.
"""

from __future__ import annotations

import numpy as np

from robot_side.link.field_geometry import wrap_angle
from robot_side.nao_model.body import (
    FOOT_HEIGHT_M,
    HIP_OFFSET_Y_M,
    HIP_OFFSET_Z_M,
    JOINT_INDEX,
    THIGH_LENGTH_M,
    TIBIA_LENGTH_M,
)

LEG_JOINTS = ("HipRoll", "HipPitch", "KneePitch", "AnklePitch", "AnkleRoll")


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def hip_position(side: str) -> np.ndarray:
    """The hip joint centre of leg ``side`` ("L" or "R") in the torso frame."""
    y = HIP_OFFSET_Y_M if side == "L" else -HIP_OFFSET_Y_M
    return np.array([0.0, y, -HIP_OFFSET_Z_M])


def leg_fk(side: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sole position (3,) and rotation (3, 3) in the torso frame for leg joints q (5,), LEG_JOINTS order."""
    hr, hp, kp, ap, ar = (float(v) for v in q)
    r_hip = rot_x(hr) @ rot_y(hp)
    knee = hip_position(side) + r_hip @ np.array([0.0, 0.0, -THIGH_LENGTH_M])
    r_knee = r_hip @ rot_y(kp)
    ankle = knee + r_knee @ np.array([0.0, 0.0, -TIBIA_LENGTH_M])
    r_sole = r_knee @ rot_y(ap) @ rot_x(ar)
    return ankle + r_sole @ np.array([0.0, 0.0, -FOOT_HEIGHT_M]), r_sole


def leg_ik(side: str, sole_position_m: np.ndarray, sole_rotation: np.ndarray | None = None) -> np.ndarray:
    """Leg joints (5,) in LEG_JOINTS order that put the sole at the given pose in the torso frame.

    An out-of-reach pose gives the straight leg pointing at it (the knee is clipped at 0).
    """
    r = np.eye(3) if sole_rotation is None else np.asarray(sole_rotation, dtype=float)
    ankle = np.asarray(sole_position_m, dtype=float) + r @ np.array([0.0, 0.0, FOOT_HEIGHT_M])
    d = ankle - hip_position(side)
    hip_roll = np.arctan2(d[1], -d[2])
    v = rot_x(-hip_roll) @ d
    l1, l2 = THIGH_LENGTH_M, TIBIA_LENGTH_M
    cos_knee = (v @ v - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    knee = float(np.arccos(np.clip(cos_knee, -1.0, 1.0)))
    u_x, u_z = -l2 * np.sin(knee), -l1 - l2 * np.cos(knee)
    hip_pitch = np.arctan2(v[0], v[2]) - np.arctan2(u_x, u_z)
    hip_pitch = wrap_angle(hip_pitch)
    m = rot_y(-(hip_pitch + knee)) @ rot_x(-hip_roll) @ r
    ankle_roll = np.arctan2(-m[1, 2], m[1, 1])
    ankle_pitch = np.arctan2(-m[2, 0], m[0, 0])
    return np.array([hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll])


def leg_indices(side: str) -> list[int]:
    """Body-order indices of LEG_JOINTS for leg ``side``."""
    return [JOINT_INDEX[side + name] for name in LEG_JOINTS]
