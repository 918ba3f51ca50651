"""Joint-space correction (thesis 4.3.2, eqs. 4.1 and 4.2).

Four correction signals [C_roll_left, C_pitch_left, C_roll_right, C_pitch_right] are added
to the hip roll and hip pitch joints of the same side; the ankles get the opposite value
(C_AnkleRoll = -C_HipRoll, C_AnklePitch = -C_HipPitch) so the feet stay parallel to the
ground. The teacher's gamma (0.1 in the thesis) is the teleop profile's scale, so the robot
receives radians and applies them as they are. The correction is applied on every m-th
tick, 1 <= m <= T (fig. 4.15: ``timestep MOD correctioninterval = 0``), and is zero otherwise.
"""

from __future__ import annotations

import numpy as np

from robot_side.nao_body import BODY_JOINT_NAMES, JOINT_INDEX

SIGNAL_NAMES: tuple[str, ...] = ("C_roll_left", "C_pitch_left", "C_roll_right", "C_pitch_right")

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


class JointSpaceCorrection:
    """Adds the joint-space correction to the model's command on every m-th tick.

    Subclasses change only :meth:`corrected_command` (the mapping from signals to joints).
    """

    def __init__(self, *, apply_every_m_ticks: int = 1, cycle_length: int | None = None) -> None:
        m = int(apply_every_m_ticks)
        if m < 1 or (cycle_length is not None and m > cycle_length):
            upper = cycle_length if cycle_length is not None else "T"
            raise ValueError(f"apply_every_m_ticks must be in 1..{upper}, got {apply_every_m_ticks}")
        self.apply_every_m_ticks = m

    def due(self, tick: int) -> bool:
        """Whether tick ``tick`` is one on which corrections are applied."""
        return tick % self.apply_every_m_ticks == 0

    def corrected_command(self, command: np.ndarray, signals: np.ndarray) -> np.ndarray:
        """The model's command with the four signals applied (eqs. 4.1, 4.2)."""
        return command + joint_space_deltas(signals)

    def apply(
        self, model_command: np.ndarray, signals: np.ndarray | None, tick: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (command, applied signals (4,), joint deltas (26,)) for this tick.

        ``signals`` None means there is no correction (no teacher intervening); the applied
        signals and deltas are then zeros and the command is the model's.
        """
        command = np.array(model_command, dtype=float)
        if signals is None or not self.due(tick):
            return command, np.zeros(len(SIGNAL_NAMES)), np.zeros(_N)
        applied = np.asarray(signals, dtype=float).copy()
        corrected = self.corrected_command(command, applied)
        return corrected, applied, corrected - command
