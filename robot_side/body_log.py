"""The Nao in 3D in the session's recording: its URDF once, then its pose every tick.

Logged by :class:`robot_side.logger.TickLogger` beside the plots (same "tick" and "time"
timelines, same column batching):

    <robot>/...                    static: the project's mesh-free URDF (robot_side.nao_model),
                                   through Rerun's URDF loader (``log_file_from_path``); its
                                   root link frame is "torso", its fixed joints in /tf_static
    robot/body/joint_transforms    per tick, one Transform3D per revolute joint of the URDF
                                   (parent link frame -> child link frame) from the MEASURED
                                   joints, computed by ``rerun.urdf.UrdfTree`` and sent columnar
    robot/body/base                per tick, Transform3D of frame "torso" in the world: ground
                                   truth where the endpoint has it (simulation); otherwise the
                                   torso angles (AngleX, AngleY; yaw unknown, 0) with the lower
                                   sole on the floor (z = 0)
    robot/body/support             per tick, a box on the support sole (the foot with more FSR
                                   load; grey when neither foot carries 0.2 kg); its frame is
                                   that sole's ("l_sole" / "r_sole")
    robot/body/support_foot        Scalars: +1 left, -1 right, 0 neither
    robot/body/correction          per tick, the applied correction drawn where it acts, in the
                                   torso frame: joint space, an arrow at each hip pointing where
                                   the hip's roll/pitch delta moves the ankle (for the straight
                                   leg); task space, an arrow at each ankle of its (x, y) offset;
                                   both magnified CORRECTION_ARROW_GAIN times

``rerun.urdf.UrdfTree`` computes the joint transforms from the same URDF text the viewer
loads, so the 3D body is what the joint values say; tests check its feet against
:mod:`robot_side.nao_model.kinematics` and PyBullet.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.endpoint import FSR_NAMES
from robot_side.nao_body import FOOT_HEIGHT_M, HIP_OFFSET_Y_M, HIP_OFFSET_Z_M, JOINT_INDEX, THIGH_LENGTH_M, TIBIA_LENGTH_M
from robot_side.nao_model.kinematics import quaternion_from_rpy, quaternion_xyzw
from robot_side.nao_model.params import ROOT_LINK, SOLE_LENGTH_M, SOLE_LINKS, SOLE_WIDTH_M
from robot_side.nao_model.urdf import ROBOT_NAME, write_urdf

JOINT_TRANSFORMS_PATH = "robot/body/joint_transforms"
BASE_PATH = "robot/body/base"
SUPPORT_PATH = "robot/body/support"
SUPPORT_FOOT_PATH = "robot/body/support_foot"
CORRECTION_PATH = "robot/body/correction"
URDF_ROOT_PATH = ROBOT_NAME

# A support foot carries at least this much of the robot's weight on its four FSRs.
SUPPORT_MIN_KG = 0.2
# Arrows are this many times the displacement they stand for (a 0.05 rad correction moves
# the ankle ~1 cm: 5 cm drawn).
CORRECTION_ARROW_GAIN = 5.0
_LEG_LENGTH_M = THIGH_LENGTH_M + TIBIA_LENGTH_M
_HIPS_M = np.array([[0.0, HIP_OFFSET_Y_M, -HIP_OFFSET_Z_M], [0.0, -HIP_OFFSET_Y_M, -HIP_OFFSET_Z_M]])
_SUPPORT_COLOURS = {1: (40, 200, 80, 200), -1: (40, 200, 80, 200), 0: (150, 150, 150, 80)}
_N_FSR = len(FSR_NAMES)


def support_foot(fsr_kg: np.ndarray | None) -> int:
    """+1 left, -1 right, 0 neither (or no FSRs): the foot with more load, if it carries SUPPORT_MIN_KG."""
    if fsr_kg is None:
        return 0
    f = np.asarray(fsr_kg, dtype=float)
    left, right = float(np.sum(f[:_N_FSR])), float(np.sum(f[_N_FSR:]))
    if max(left, right) < SUPPORT_MIN_KG or not np.isfinite(left + right):
        return 0
    return 1 if left >= right else -1


class BodyLog:
    """Buffers one tick's body pose per call to :meth:`add`; :meth:`send` sends the buffer columnar.

    Args:
        rr: the ``rerun`` module. rec: the session's RecordingStream.
        correction_space: "joint" (hips) or "task" (feet): where the correction arrows start.
    """

    def __init__(self, rr: Any, rec: Any, *, correction_space: str = "joint") -> None:
        import pyarrow as pa

        if correction_space not in ("joint", "task"):
            raise ValueError(f"correction_space {correction_space!r}: 'joint' or 'task'")
        self._rr, self._rec, self._pa = rr, rec, pa
        self.correction_space = correction_space
        self._dir = tempfile.TemporaryDirectory(prefix="mrmc-urdf-")
        self.urdf_path: Path = write_urdf(self._dir.name)
        rec.log_file_from_path(self.urdf_path, static=True)
        self.tree = rr.urdf.UrdfTree.from_file_path(self.urdf_path)
        self.joint_names: tuple[str, ...] = tuple(j.name for j in self.tree.joints() if j.joint_type == "revolute")
        self._joint_index = np.array([JOINT_INDEX[n] for n in self.joint_names])
        self._names_row = list(self.joint_names)
        rec.log(CORRECTION_PATH, rr.CoordinateFrame(ROOT_LINK), static=True)
        rec.log(SUPPORT_FOOT_PATH, rr.SeriesLines(names=["support foot (+1 left, -1 right)"]), static=True)
        self._ticks: list[int] = []
        self._t_ns: list[int] = []
        # The joints are sent on their own turn, so they keep their own tick lists.
        self._joints: list[np.ndarray] = []
        self._joint_ticks: list[int] = []
        self._joint_t_ns: list[int] = []
        self._base_xyz: list[np.ndarray] = []
        self._base_quat: list[np.ndarray] = []
        self._support: list[int] = []
        self._arrow_origins: list[np.ndarray] = []
        self._arrow_vectors: list[np.ndarray] = []
        self._last_support_frame = SOLE_LINKS[0]
        self._support_frames: list[str] = []

    def close(self) -> None:
        self._dir.cleanup()

    def __len__(self) -> int:
        return max(len(self._ticks), len(self._joints))

    def add(self, *, tick: int, t_ns: int, measured_joints: np.ndarray, base_position_m: np.ndarray | None,
            base_rpy_rad: np.ndarray | None, torso_angle_rad: np.ndarray, fsr_kg: np.ndarray | None,
            applied_correction: np.ndarray) -> None:
        q = np.asarray(measured_joints, dtype=float)
        self._ticks.append(tick)
        self._t_ns.append(t_ns)
        self._joints.append(q[self._joint_index])
        self._joint_ticks.append(tick)
        self._joint_t_ns.append(t_ns)
        if base_position_m is not None and base_rpy_rad is not None:
            self._base_xyz.append(np.asarray(base_position_m, dtype=float))
            self._base_quat.append(quaternion_from_rpy(base_rpy_rad))
        else:
            xyz, quat = _pose_from_torso_angles(q, torso_angle_rad)
            self._base_xyz.append(xyz)
            self._base_quat.append(quat)
        s = support_foot(fsr_kg)
        self._support.append(s)
        if s:
            self._last_support_frame = SOLE_LINKS[0] if s > 0 else SOLE_LINKS[1]
        self._support_frames.append(self._last_support_frame)
        c = np.asarray(applied_correction, dtype=float)
        if self.correction_space == "joint":
            # [C_roll_left, C_pitch_left, C_roll_right, C_pitch_right]: the ankle moves -pitch in x, roll in y.
            origins = _HIPS_M
            vectors = np.array([[-c[1], c[0], 0.0], [-c[3], c[2], 0.0]]) * _LEG_LENGTH_M
        else:
            from robot_side.walk.task_space import feet_positions

            left, right = feet_positions(q)
            origins = _HIPS_M + np.vstack([left, right])
            vectors = np.array([[c[0], c[1], 0.0], [c[2], c[3], 0.0]])
        self._arrow_origins.append(origins)
        self._arrow_vectors.append(vectors * CORRECTION_ARROW_GAIN)

    def send(self) -> None:
        """Send what :meth:`add` buffered: joint transforms, base, support foot, correction."""
        self.send_joints()
        self.send_rest()

    def _indexes(self, ticks: list[int], t_ns: list[int], repeat: int = 1) -> list[Any]:
        rr = self._rr
        k = np.asarray(ticks, dtype=np.int64)
        t = np.asarray(t_ns, dtype=np.int64)
        if repeat > 1:
            k, t = np.repeat(k, repeat), np.repeat(t, repeat)
        return [rr.TimeColumn("tick", sequence=k), rr.TimeColumn("time", duration=t.astype("timedelta64[ns]"))]

    def send_joints(self) -> None:
        """The buffered joint transforms (one Rust call for all rows, one column chunk)."""
        rr, pa = self._rr, self._pa
        n = len(self._joints)
        if n == 0:
            return
        names = pa.array([self._names_row] * n, type=pa.list_(pa.utf8()))
        values = pa.array([row.tolist() for row in self._joints], type=pa.list_(pa.float64()))
        flat = self.tree.compute_joint_transform_batches(names, values).flatten()
        k = len(self.joint_names)
        self._rec.send_columns(
            JOINT_TRANSFORMS_PATH, indexes=self._indexes(self._joint_ticks, self._joint_t_ns, repeat=k),
            columns=rr.Transform3D.columns(
                translation=flat.field("translation").flatten().to_numpy().reshape(-1, 3),
                quaternion=flat.field("quaternion").flatten().to_numpy().reshape(-1, 4),
                parent_frame=flat.field("parent_frame"), child_frame=flat.field("child_frame"),
            ),
        )
        self._joints.clear()
        self._joint_ticks.clear()
        self._joint_t_ns.clear()

    def send_rest(self) -> None:
        """The buffered base pose, support foot and correction arrows; then the buffer is empty."""
        rr = self._rr
        n = len(self._ticks)
        if n == 0:
            return
        idx = self._indexes(self._ticks, self._t_ns)
        self._rec.send_columns(BASE_PATH, indexes=idx, columns=rr.Transform3D.columns(
            translation=np.asarray(self._base_xyz), quaternion=np.asarray(self._base_quat),
            child_frame=[ROOT_LINK] * n))
        half = np.array([SOLE_LENGTH_M / 2, SOLE_WIDTH_M / 2, 0.002])
        self._rec.send_columns(SUPPORT_PATH, indexes=idx, columns=[
            *rr.CoordinateFrame.columns(frame=self._support_frames),
            *rr.Boxes3D.columns(half_sizes=np.tile(half, (n, 1)), centers=np.tile([0.02, 0.0, 0.002], (n, 1)),
                                colors=[_SUPPORT_COLOURS[s] for s in self._support]),
        ])
        self._rec.send_columns(SUPPORT_FOOT_PATH, indexes=idx,
                               columns=rr.Scalars.columns(scalars=np.asarray(self._support, dtype=float)))
        self._rec.send_columns(CORRECTION_PATH, indexes=idx, columns=rr.Arrows3D.columns(
            origins=np.vstack(self._arrow_origins), vectors=np.vstack(self._arrow_vectors)).partition([2] * n))
        for buf in (self._ticks, self._t_ns, self._base_xyz, self._base_quat, self._support, self._support_frames,
                    self._arrow_origins, self._arrow_vectors):
            buf.clear()


def _pose_from_torso_angles(q: np.ndarray, torso_angle_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A real robot's torso pose: the measured roll and pitch, yaw 0, the lower sole on z = 0.

    The soles are placed with the leg FK of the task-space correction (HipYawPitch 0, sole
    FOOT_HEIGHT_M under the ankle): a few microseconds a tick, against ~1 ms for the full chain.
    """
    from robot_side.nao_model.kinematics import rotation_from_torso_angles
    from robot_side.walk.task_space import feet_positions

    rot = rotation_from_torso_angles(float(torso_angle_rad[0]), float(torso_angle_rad[1]))
    left, right = feet_positions(q)
    soles = (_HIPS_M + np.vstack([left, right]) - np.array([0.0, 0.0, FOOT_HEIGHT_M])) @ rot.T
    return np.array([0.0, 0.0, -float(np.min(soles[:, 2]))]), quaternion_xyzw(rot)
