"""Joint-space correction (thesis 4.3.2, eqs. 4.1 and 4.2).

Four correction signals [C_roll_left, C_pitch_left, C_roll_right, C_pitch_right] are added
to the hip roll and hip pitch joints of the same side; the ankles get the opposite value
(C_AnkleRoll = -C_HipRoll, C_AnklePitch = -C_HipPitch) so the feet stay parallel to the
ground. The teacher's gamma (0.1 in the thesis) is the teleop profile's scale, so the robot
receives radians and applies them as they are. *When* a correction is applied (every n-th
tick, fig. 4.15) is reuse's business: ``robot_side.walk.controller`` wraps this mapping in
``robot_side.mc.reuse.EveryNthTick``.
"""

from __future__ import annotations

import numpy as np

from robot_side.nao_model.body import BODY_JOINT_NAMES, JOINT_INDEX
from robot_side.link.vocabulary import JOINT_SIGNAL_NAMES as SIGNAL_NAMES  # rad

# (hip joint, ankle joint) that each signal drives, in SIGNAL_NAMES order.
SIGNAL_JOINTS: tuple[tuple[str, str], ...] = (
    ("LHipRoll", "LAnkleRoll"),
    ("LHipPitch", "LAnklePitch"),
    ("RHipRoll", "RAnkleRoll"),
    ("RHipPitch", "RAnklePitch"),
)

_N = len(BODY_JOINT_NAMES)
# (26, 4) linear map: deltas = MAP @ signals; +1 on the hip, -1 on the same side's ankle.
JOINT_SPACE_MAP = np.zeros((_N, len(SIGNAL_NAMES)))
for _i, (_hip, _ankle) in enumerate(SIGNAL_JOINTS):
    JOINT_SPACE_MAP[JOINT_INDEX[_hip], _i] = 1.0
    JOINT_SPACE_MAP[JOINT_INDEX[_ankle], _i] = -1.0


def joint_space_deltas(signals: np.ndarray) -> np.ndarray:
    """The (26,) body-order joint deltas for four correction signals (rad)."""
    c = np.asarray(signals, dtype=float)
    if c.shape != (len(SIGNAL_NAMES),):
        raise ValueError(f"joint-space correction needs {len(SIGNAL_NAMES)} signals, got shape {c.shape}")
    return JOINT_SPACE_MAP @ c
