"""Task-space correction (thesis 4.3.3): feet offsets through leg FK and the simplified IK.

Frames and signs are NAOqi's (``robot_side.nao_model.body`` / the URDF): the torso frame has x
forward, y left, z up; each leg is HipRoll (about +x) then HipPitch, KneePitch, AnklePitch
(about +y) then AnkleRoll (about +x), thigh and tibia hanging along -z. KneePitch > 0 bends
the knee (the knee goes forward), HipPitch < 0 swings the leg forward, LHipRoll > 0 moves the
left foot outward (+y). HipYawPitch is assumed 0, as in the thesis for the straight walk, so
the hip joint centre is the pelvis origin (0, +-HIP_OFFSET_Y, -HIP_OFFSET_Z).

The *foot position* is the ankle joint centre relative to that hip centre, in torso axes
(the thesis's translation vector t of Pos). Offsets of the sole and of the ankle are the same
when the foot's orientation is kept, which the mapping does.

The IK is eqs. 4.3-4.8 rewritten for these signs:

- d_foot = |t|; beta = arccos((l_thigh^2 + l_tibia^2 - d_foot^2) / (2 l_thigh l_tibia)) (4.4);
  KneePitch = pi - beta (the thesis's exterior angle: 0 for the straight leg);
- gamma = arccos((l_tibia^2 + d_foot^2 - l_thigh^2) / (2 l_tibia d_foot)) (4.5) and
  theta = atan2(t_x, sqrt(t_y^2 + t_z^2)) (4.6); the thesis's ankle pitch gamma + theta is
  measured in its own frame, in NAOqi's the flat-foot ankle pitch is theta - gamma;
- HipRoll = atan2(t_y, -t_z) (the thesis's pi - atan2(t_y, t_z) with t_z < 0 and NAOqi's sign);
- AnkleRoll = foot roll - HipRoll (4.7, foot roll = arcsin(p_32) = 0 for a foot parallel to
  the ground);
- HipPitch = -(KneePitch + AnklePitch) (4.8), which is exactly "the foot's pitch is 0".

A foot that is not parallel to the ground keeps its sole's plane through the mapping
(:func:`leg_ik_keep_sole`; two ankle joints can hold a plane, not also its yaw), so a zero
offset returns the command unchanged.
"""

from __future__ import annotations

import math

import numpy as np

from robot_side.nao_model.body import (
    BODY_JOINT_NAMES,
    HIP_OFFSET_Y_M,
    HIP_OFFSET_Z_M,
    JOINT_INDEX,
    THIGH_LENGTH_M,
    TIBIA_LENGTH_M,
)
# The task-space correction signals (m): thesis 4.1.3, <C_X^left, C_Y^left, C_X^right, C_Y^right>.
from robot_side.link.vocabulary import TASK_SIGNAL_NAMES

LEG_JOINTS: tuple[str, ...] = ("HipRoll", "HipPitch", "KneePitch", "AnklePitch", "AnkleRoll")
SIDES: tuple[str, ...] = ("L", "R")

_L1 = THIGH_LENGTH_M
_L2 = TIBIA_LENGTH_M
# The ankle can come no closer to the hip than |l1 - l2| and no farther than l1 + l2.
MIN_REACH_M = abs(_L1 - _L2) + 1e-9
MAX_REACH_M = _L1 + _L2
_N = len(BODY_JOINT_NAMES)
_LEG_INDEX = {side: tuple(JOINT_INDEX[side + j] for j in LEG_JOINTS) for side in SIDES}


def leg_indices(side: str) -> tuple[int, ...]:
    """Body-order indices of LEG_JOINTS for leg ``side`` ("L" or "R")."""
    return _LEG_INDEX[side]


def hip_position_m(side: str) -> np.ndarray:
    """The hip joint centre of leg ``side`` in the torso frame (HipYawPitch = 0)."""
    return np.array([0.0, HIP_OFFSET_Y_M if side == "L" else -HIP_OFFSET_Y_M, -HIP_OFFSET_Z_M])


def leg_fk(q: np.ndarray) -> np.ndarray:
    """Ankle position (3,) relative to the hip for leg joints q (5,) in LEG_JOINTS order."""
    hr, hp, kp = float(q[0]), float(q[1]), float(q[2])
    # In the leg's sagittal plane (after hip roll): thigh at angle hp, tibia at hp + kp.
    x = -_L1 * math.sin(hp) - _L2 * math.sin(hp + kp)
    z = -_L1 * math.cos(hp) - _L2 * math.cos(hp + kp)
    s, c = math.sin(hr), math.cos(hr)
    return np.array([x, -s * z, c * z])


def foot_rotation(q: np.ndarray) -> np.ndarray:
    """The foot's rotation (3, 3) in torso axes: Rx(hr) Ry(hp + kp + ap) Rx(ar)."""
    hr, hp, kp, ap, ar = (float(v) for v in q)
    def rx(a: float) -> np.ndarray:
        return np.array([[1.0, 0.0, 0.0], [0.0, math.cos(a), -math.sin(a)], [0.0, math.sin(a), math.cos(a)]])
    b = hp + kp + ap
    ry = np.array([[math.cos(b), 0.0, math.sin(b)], [0.0, 1.0, 0.0], [-math.sin(b), 0.0, math.cos(b)]])
    return rx(hr) @ ry @ rx(ar)


def leg_reachable(position_m: np.ndarray) -> bool:
    """Whether the ankle can be at ``position_m`` relative to the hip (leg length only, not limits)."""
    p = np.asarray(position_m, dtype=float)
    d = float(np.linalg.norm(p))
    return MIN_REACH_M <= d <= MAX_REACH_M and p[2] < 0.0


def leg_ik(position_m: np.ndarray, *, foot_roll_rad: float = 0.0, foot_pitch_rad: float = 0.0,
           strict: bool = False) -> np.ndarray:
    """Leg joints (5,) in LEG_JOINTS order putting the ankle at ``position_m`` relative to the hip.

    ``foot_roll_rad`` / ``foot_pitch_rad`` are the joint-space orientation sums
    (HipRoll + AnkleRoll, HipPitch + KneePitch + AnklePitch); 0 and 0 keep the foot
    parallel to the ground. An unreachable position raises with ``strict``; otherwise the
    distance is clamped into reach (the straight leg pointing at it, or the fully bent one).
    """
    tx, ty, tz = (float(v) for v in position_m)
    d = math.sqrt(tx * tx + ty * ty + tz * tz)
    if strict and not leg_reachable(position_m):
        raise ValueError(f"foot position {position_m} is out of the leg's reach "
                         f"({MIN_REACH_M:.4f} .. {MAX_REACH_M:.4f} m, below the hip)")
    d_c = min(max(d, MIN_REACH_M), MAX_REACH_M)
    cos_beta = (_L1 * _L1 + _L2 * _L2 - d_c * d_c) / (2.0 * _L1 * _L2)
    knee = math.pi - math.acos(max(-1.0, min(1.0, cos_beta)))          # eq. 4.4, KneePitch = pi - beta
    cos_gamma = (_L2 * _L2 + d_c * d_c - _L1 * _L1) / (2.0 * _L2 * d_c)
    gamma = math.acos(max(-1.0, min(1.0, cos_gamma)))                   # eq. 4.5
    theta = math.atan2(tx, math.sqrt(ty * ty + tz * tz))                # eq. 4.6
    ankle_pitch_flat = theta - gamma
    hip_roll = math.atan2(ty, -tz)
    hip_pitch = -(knee + ankle_pitch_flat)                              # eq. 4.8
    ankle_pitch = ankle_pitch_flat + float(foot_pitch_rad)
    ankle_roll = float(foot_roll_rad) - hip_roll                        # eq. 4.7
    return np.array([hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll])


def leg_ik_keep_sole(position_m: np.ndarray, sole_normal: np.ndarray, *, strict: bool = False) -> np.ndarray:
    """Leg joints putting the ankle at ``position_m`` with the sole's plane normal ``sole_normal``.

    The ankle has two joints, so the sole's *plane* (its normal, torso axes) is kept exactly
    while its yaw about that normal follows the leg; for a sole parallel to the ground
    (normal +z) this is :func:`leg_ik` with a flat foot.
    """
    q = leg_ik(position_m, strict=strict)
    hr, hp, kp = float(q[0]), float(q[1]), float(q[2])
    n = np.asarray(sole_normal, dtype=float)
    n = n / np.linalg.norm(n)
    # m = Rx(-hr) n must equal Ry(b) Rx(ar) e_z = (cos ar sin b, -sin ar, cos ar cos b).
    c, s = math.cos(hr), math.sin(hr)
    mx, my, mz = n[0], c * n[1] + s * n[2], -s * n[1] + c * n[2]
    ankle_roll = math.asin(max(-1.0, min(1.0, -my)))
    pitch_sum = math.atan2(mx, mz)
    q[3] = pitch_sum - hp - kp
    q[4] = ankle_roll
    return q


def feet_positions(command_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) ankle positions (3,) relative to their hips for a (26,) body-order command."""
    c = np.asarray(command_rad, dtype=float)
    return leg_fk(c[list(_LEG_INDEX["L"])]), leg_fk(c[list(_LEG_INDEX["R"])])


def with_feet_positions(command_rad: np.ndarray, left_m: np.ndarray, right_m: np.ndarray) -> np.ndarray:
    """The command with the leg joints re-solved so the ankles are at ``left_m`` / ``right_m``.

    Every other joint (arms, head, HipYawPitch) is unchanged; each sole keeps the plane it
    had in the command (:func:`leg_ik_keep_sole`), so feet parallel to the ground stay so.
    """
    out = np.array(command_rad, dtype=float)
    for side, pos in (("L", left_m), ("R", right_m)):
        idx = list(_LEG_INDEX[side])
        out[idx] = leg_ik_keep_sole(pos, foot_rotation(out[idx])[:, 2])
    return out


def task_space_command(command_rad: np.ndarray, offsets_m: np.ndarray) -> np.ndarray:
    """Fig. 4.16 lines 5, 11-13: FK(wc(t)), add [x_l, y_l, x_r, y_r] to the feet, IK back."""
    o = np.asarray(offsets_m, dtype=float)
    if o.shape != (len(TASK_SIGNAL_NAMES),):
        raise ValueError(f"task-space correction needs {len(TASK_SIGNAL_NAMES)} signals, got shape {o.shape}")
    left, right = feet_positions(command_rad)
    left = left + np.array([o[0], o[1], 0.0])
    right = right + np.array([o[2], o[3], 0.0])
    return with_feet_positions(command_rad, left, right)
