"""Forward kinematics of the mesh-free Nao from its parameter table (:mod:`.params`).

Every link's pose in the torso frame for a (26,) body-order joint vector: each joint is its
URDF origin (xyz, then roll-pitch-yaw about fixed axes) followed by a rotation about its
axis by the joint's value; fixed joints have no rotation. This is the project's own FK:
the viewer's 3D body (Rerun's URDF loader and ``rerun.urdf.UrdfTree``) is checked against
it (``mrmc review --check-body``).
"""

from __future__ import annotations

import math

import numpy as np

from robot_side.nao_model.body import JOINT_INDEX
from robot_side.nao_model.params import LINKS, ROOT_LINK


def rotation_rpy(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF's rpy: Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def rotation_axis_angle(axis: tuple[float, float, float], angle_rad: float) -> np.ndarray:
    """Rodrigues' rotation about a (not necessarily unit) axis."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle_rad) * k + (1.0 - math.cos(angle_rad)) * (k @ k)


def _pose(rotation: np.ndarray, translation: np.ndarray | tuple[float, ...]) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = translation
    return out


_ORIGINS = {link.name: _pose(rotation_rpy(link.origin_rpy_rad), link.origin_xyz_m)
            for link in LINKS if link.parent is not None}


def link_poses(joint_positions_rad: np.ndarray) -> dict[str, np.ndarray]:
    """Every link's (4, 4) pose in the torso frame for a (26,) body-order joint vector."""
    q = np.asarray(joint_positions_rad, dtype=float)
    poses: dict[str, np.ndarray] = {ROOT_LINK: np.eye(4)}
    for link in LINKS:  # parents come before children
        if link.parent is None:
            continue
        pose = poses[link.parent] @ _ORIGINS[link.name]
        if link.joint_type == "revolute":
            pose = pose @ _pose(rotation_axis_angle(link.axis, float(q[JOINT_INDEX[link.joint]])), (0.0, 0.0, 0.0))
        poses[link.name] = pose
    return poses


def rotation_from_torso_angles(roll_rad: float, pitch_rad: float) -> np.ndarray:
    """The torso's world rotation from NAOqi's AngleX (roll) and AngleY (pitch), yaw unknown (0)."""
    return rotation_rpy((roll_rad, pitch_rad, 0.0))


def quaternion_xyzw(rotation: np.ndarray) -> np.ndarray:
    """A unit quaternion (x, y, z, w) from a rotation matrix (Shepperd's method)."""
    m = rotation
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q)


def quaternion_from_rpy(rpy: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of URDF/PyBullet roll-pitch-yaw (Rz Ry Rx)."""
    r, p, y = (0.5 * float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def rotation_from_quaternion(xyzw: np.ndarray) -> np.ndarray:
    """The rotation matrix of a quaternion (x, y, z, w); normalised first."""
    x, y, z, w = np.asarray(xyzw, dtype=float) / np.linalg.norm(xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def pose_matrix(rotation: np.ndarray, translation: np.ndarray | tuple[float, ...]) -> np.ndarray:
    """A (4, 4) homogeneous transform."""
    return _pose(rotation, translation)
