"""The Nao in 3D in the session's recording: its URDF once, then its pose every tick.

Logged by :class:`robot_side.recording.logger.TickLogger` beside the plots (same "tick" and "time"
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
    robot/body/support             a (static) box on the support sole: the foot with more FSR
                                   load; its frame, per tick, is that sole's ("l_sole" /
                                   "r_sole"), kept while neither foot carries 0.2 kg
    robot/body/support_foot        Scalars: +1 left, -1 right, 0 neither
    robot/body/correction          per tick, the applied correction drawn where it acts, in the
                                   torso frame, from each ankle (outside the body's shell, where a
                                   person looks): joint space, where the hip's roll/pitch delta
                                   moves that ankle (for the straight leg); task space, the foot's
                                   (x, y) offset; magnified CORRECTION_ARROW_GAIN[space] times, in
                                   magenta

``rerun.urdf.UrdfTree`` computes the joint transforms from the same URDF text the viewer
loads, so the 3D body is what the joint values say; tests check its feet against
:mod:`robot_side.nao_model.kinematics` and PyBullet.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.endpoints.protocol import FSR_NAMES
from robot_side.recording.columns import Rows, time_columns
from robot_side.link.vocabulary import MODEL_SENSOR_NAMES
from robot_side.nao_model.body import FOOT_HEIGHT_M, HIP_OFFSET_Y_M, HIP_OFFSET_Z_M, JOINT_INDEX, THIGH_LENGTH_M, TIBIA_LENGTH_M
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
# Arrows are this many times the displacement they stand for, per correction space: a typical
# joint-space correction (0.01 rad, ~2 mm at the ankle) draws 10 cm, long enough to see beside
# the 0.58 m robot (at 20x it was a dot on the ankle); a task-space foot offset, at most 2 cm in
# the shipped profiles, draws up to 40 cm.
CORRECTION_ARROW_GAIN = {"joint": 50.0, "task": 20.0}
# Magenta: nothing else in the 3D view has it (the V5's shell is white and grey, its tibias orange).
CORRECTION_ARROW_COLOUR = (235, 60, 235)
_LEG_LENGTH_M = THIGH_LENGTH_M + TIBIA_LENGTH_M
_HIPS_M = np.array([[0.0, HIP_OFFSET_Y_M, -HIP_OFFSET_Z_M], [0.0, -HIP_OFFSET_Y_M, -HIP_OFFSET_Z_M]])
_N_FSR = len(FSR_NAMES)
_ANGLE_INDEX = [MODEL_SENSOR_NAMES.index("AngleX"), MODEL_SENSOR_NAMES.index("AngleY")]


def support_foot(fsr_kg: np.ndarray | None) -> int:
    """+1 left, -1 right, 0 neither (or no FSRs): the foot with more load, if it carries SUPPORT_MIN_KG."""
    if fsr_kg is None:
        return 0
    f = np.asarray(fsr_kg, dtype=float)
    left, right = float(np.sum(f[:_N_FSR])), float(np.sum(f[_N_FSR:]))
    if max(left, right) < SUPPORT_MIN_KG or not np.isfinite(left + right):
        return 0
    return 1 if left >= right else -1


class _Arrow:
    """An Arrow array handed to ``rr.ComponentColumn`` as it is (no per-row Python conversion)."""

    __slots__ = ("array",)

    def __init__(self, array: Any) -> None:
        self.array = array

    def as_arrow_array(self) -> Any:
        return self.array


class BodyLog:
    """The body's five entities (joint transforms, base, support frame, support-foot scalar,
    correction arrows), each sent columnar from the tick frames handed to it.

    ``sends`` lists one send per entity, each taking ``[(t_ns, TickFrame), ...]``;
    :class:`~robot_side.recording.logger.TickLogger` gives each a turn of its round-robin and its sender
    thread (robot_side.recording.columns) calls it with the frames since the entity's last turn, in
    order: the rows are computed there, not in the tick.

    Args:
        rr: the ``rerun`` module. rec: the session's RecordingStream.
        correction_space: "joint" or "task": what the correction arrows draw.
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
        self._names_cache: dict[int, Any] = {}
        rec.log(CORRECTION_PATH, rr.CoordinateFrame(ROOT_LINK), static=True)
        rec.log(CORRECTION_PATH, rr.Arrows3D.from_fields(colors=[CORRECTION_ARROW_COLOUR], radii=[0.006]), static=True)
        rec.log(SUPPORT_FOOT_PATH, rr.SeriesLines(names=["support foot (+1 left, -1 right)"]), static=True)
        # The support marker's box is static; only the frame it sits in changes per tick.
        rec.log(SUPPORT_PATH, rr.Boxes3D(half_sizes=[[SOLE_LENGTH_M / 2, SOLE_WIDTH_M / 2, 0.002]],
                                         centers=[[0.02, 0.0, 0.002]], colors=[(40, 200, 80, 200)]), static=True)
        self._support_frame = SOLE_LINKS[0]
        self.sends = (self.send_joints, self.send_base, self.send_support, self.send_support_foot,
                      self.send_correction)

    def close(self) -> None:
        self._dir.cleanup()

    # -- one entity's row of a tick frame (None: no row on that tick) ---------------------------
    @staticmethod
    def _valid_joints(frame: Any) -> np.ndarray | None:
        """The measured joints; None for a faulty frame (NaN joints leave the body where it was)."""
        q = np.asarray(frame.measured_joints, dtype=float)
        return q if np.all(np.isfinite(q)) else None

    def _joints_row(self, frame: Any) -> Any:
        q = self._valid_joints(frame)
        return None if q is None else q[self._joint_index]

    def _base_row(self, frame: Any) -> Any:
        q = self._valid_joints(frame)
        if q is None:
            return None
        if frame.base_position_m is not None and frame.base_rpy_rad is not None:
            return (frame.base_position_m, quaternion_from_rpy(frame.base_rpy_rad))
        torso = frame.sensors_raw[_ANGLE_INDEX]
        return _pose_from_torso_angles(q, torso) if np.all(np.isfinite(torso)) else None

    def _support_row(self, frame: Any) -> str:
        """The support sole's frame, kept while neither foot carries SUPPORT_MIN_KG (frames in order)."""
        s = support_foot(frame.fsr_kg)
        if s:
            self._support_frame = SOLE_LINKS[0] if s > 0 else SOLE_LINKS[1]
        return self._support_frame

    def _arrows_row(self, frame: Any) -> Any:
        q = self._valid_joints(frame)
        if q is None:
            return None
        return correction_arrows(q, frame.applied_correction, self.correction_space)

    # -- the sends --------------------------------------------------------------------------
    def _vectors(self, values: Any, component: Any) -> Any:
        """``values`` as ``component``'s own Arrow type (e.g. ``rr.components.Vector3D``).

        The viewer matches a column on its exact type: a fixed-size list whose items are
        nullable (pyarrow's default) is "none of the expected physical types" and is not drawn.
        """
        pa = self._pa
        return pa.FixedSizeListArray.from_arrays(pa.array(np.asarray(values, dtype=np.float32).ravel()),
                                                 type=component.arrow_type())

    def _send(self, path: str, rows: Rows, columns: list[Any], repeat: int = 1) -> None:
        self._rec.send_columns(path, indexes=time_columns(self._rr, rows.ticks, rows.t_ns, repeat), columns=columns)

    def send_joints(self, frames: list[tuple[int, Any]]) -> None:
        """The joint transforms: one Rust call computes every row, its Arrow output is sent as it is."""
        rows = Rows(frames, self._joints_row)
        n = len(rows.ticks)
        if n == 0:
            return
        rr, pa = self._rr, self._pa
        names = self._names_cache.get(n)
        if names is None:
            names = self._names_cache[n] = pa.array([list(self.joint_names)] * n, type=pa.list_(pa.utf8()))
        k = len(self.joint_names)
        values = pa.ListArray.from_arrays(pa.array(np.arange(0, (n + 1) * k, k, dtype=np.int32)),
                                          pa.array(np.concatenate(rows.rows)))
        flat = self.tree.compute_joint_transform_batches(names, values).flatten()
        t3 = rr.Transform3D
        self._send(JOINT_TRANSFORMS_PATH, rows, [
            rr.ComponentColumn(t3.descriptor_translation(), _Arrow(flat.field("translation"))),
            rr.ComponentColumn(t3.descriptor_quaternion(), _Arrow(flat.field("quaternion"))),
            rr.ComponentColumn(t3.descriptor_parent_frame(), _Arrow(flat.field("parent_frame"))),
            rr.ComponentColumn(t3.descriptor_child_frame(), _Arrow(flat.field("child_frame"))),
        ], repeat=k)

    def send_base(self, frames: list[tuple[int, Any]]) -> None:
        rows = Rows(frames, self._base_row)
        n = len(rows.ticks)
        if n == 0:
            return
        rr, pa = self._rr, self._pa
        t3, c = rr.Transform3D, rr.components
        translations = self._vectors([r[0] for r in rows.rows], c.Translation3D)
        quaternions = self._vectors([r[1] for r in rows.rows], c.RotationQuat)
        self._send(BASE_PATH, rows, [
            rr.ComponentColumn(t3.descriptor_translation(), _Arrow(translations)),
            rr.ComponentColumn(t3.descriptor_quaternion(), _Arrow(quaternions)),
            rr.ComponentColumn(t3.descriptor_child_frame(), _Arrow(pa.array([ROOT_LINK] * n, type=pa.utf8()))),
        ])

    def send_support(self, frames: list[tuple[int, Any]]) -> None:
        rows = Rows(frames, self._support_row)
        if not rows.ticks:
            return
        rr, pa = self._rr, self._pa
        self._send(SUPPORT_PATH, rows, [rr.ComponentColumn(rr.CoordinateFrame.descriptor_frame(),
                                                           _Arrow(pa.array(rows.rows, type=pa.utf8())))])

    def send_support_foot(self, frames: list[tuple[int, Any]]) -> None:
        rows = Rows(frames, lambda f: float(support_foot(f.fsr_kg)))
        if not rows.ticks:
            return
        rr, pa = self._rr, self._pa
        self._send(SUPPORT_FOOT_PATH, rows, [rr.ComponentColumn(
            rr.Scalars.descriptor_scalars(), _Arrow(pa.array(np.asarray(rows.rows, dtype=np.float64))))])

    def send_correction(self, frames: list[tuple[int, Any]]) -> None:
        rows = Rows(frames, self._arrows_row)
        n = len(rows.ticks)
        if n == 0:
            return
        rr = self._rr
        offsets = np.arange(0, 2 * n + 1, 2, dtype=np.int32)
        origins = np.concatenate([r[0] for r in rows.rows])
        vectors = np.asarray([r[1] for r in rows.rows]).reshape(-1, 3)
        a3, c = rr.Arrows3D, rr.components
        self._send(CORRECTION_PATH, rows, [
            rr.ComponentColumn(a3.descriptor_origins(), _Arrow(self._vectors(origins, c.Position3D)), offsets=offsets),
            rr.ComponentColumn(a3.descriptor_vectors(), _Arrow(self._vectors(vectors, c.Vector3D)), offsets=offsets),
        ])


def correction_arrows(q: np.ndarray, correction: Any, space: str) -> tuple[np.ndarray, np.ndarray]:
    """(origins (2, 3), vectors (2, 3)) in the torso frame: the arrows that draw ``correction``.

    Both start at the ankles (the leg FK of the task-space correction). Joint space
    ``[C_roll_left, C_pitch_left, C_roll_right, C_pitch_right]``: where each hip's delta moves
    its ankle, for the straight leg (-pitch in x, roll in y). Task space: each foot's (x, y)
    offset. Magnified CORRECTION_ARROW_GAIN[space] times. (At the hips, where a joint-space
    correction acts, the arrows were inside the thighs' shell.)
    """
    from robot_side.walk.task_space import feet_positions

    c = np.asarray(correction, dtype=float)
    left, right = feet_positions(q)
    ankles = _HIPS_M + np.vstack([left, right])
    if space == "joint":
        k = _LEG_LENGTH_M * CORRECTION_ARROW_GAIN[space]
        return ankles, np.array([[-c[1] * k, c[0] * k, 0.0], [-c[3] * k, c[2] * k, 0.0]])
    k = CORRECTION_ARROW_GAIN[space]
    return ankles, np.array([[c[0] * k, c[1] * k, 0.0], [c[2] * k, c[3] * k, 0.0]])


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
    return (0.0, 0.0, -float(np.min(soles[:, 2]))), quaternion_xyzw(rot)
