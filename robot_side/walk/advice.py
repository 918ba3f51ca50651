"""A-OPI advice operators on a walk cycle (thesis 2.3, 4.2.2, fig. 4.4).

O = {ScaleSwing, ChangeFeetDistance, ChangeArms}; each f_o(X_o, wc) returns a new
:class:`WalkCycle` whose provenance records the advice (``provenance["advice"]`` gets one
``{"operator", "args", "time"}`` entry per application).

- ``ScaleSwing(k)``: scales the hip roll commands, which make the lateral swing. The thesis
  uses k in [0, 1] (its Nao swung too much); k up to 2 is accepted for a walk that swings too
  little to unload the swing foot (measured on the simulated Nao, less swing fell sooner).
  They are scaled *about their mean over the cycle*: scaling the raw angles would also pull
  both legs' mean roll (the stance width) towards 0; about the mean only the swing shrinks.
  The same side's ankle roll gets the opposite change (as eq. 4.1 does for corrections) so
  the soles stay as parallel to the ground as they were.
- ``ChangeFeetDistance(d_mm)``: d mm more between the feet along Y, d/2 per foot, through
  the task-space FK/IK at every phase (:mod:`robot_side.walk.task_space`).
- ``ChangeArms(angle_rad)``: raises (> 0) or lowers (< 0) both arms in the Y-Z plane: the
  shoulder roll moves each arm away from the body by ``angle_rad`` (LShoulderRoll + angle,
  RShoulderRoll - angle), clipped to the joint limits.

On the wire an operator is named by its index in ``robot_side.link.wire.ADVICE_OPERATORS``; the
teacher's views bind keys to advice steps (``teleop.live_view.ADVICE_KEYS``).
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from robot_side.nao_model.body import JOINT_INDEX, LOWER_RAD, UPPER_RAD
from robot_side.walk.cycle import WalkCycle
from robot_side.walk.task_space import feet_positions, with_feet_positions
from robot_side.link.wire import ADVICE_OPERATORS


def _now_utc() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


class AdviceOperator(Protocol):
    """An advice operator f_o with its arguments X_o bound.

    Attributes:
        name: the thesis's operator name.
    """

    name: str

    def args(self) -> dict[str, Any]:
        """X_o, as recorded in the cycle's provenance."""
        ...

    def apply(self, cycle: WalkCycle) -> WalkCycle:
        """wc' = f_o(X_o, wc)."""
        ...


def _record(op: AdviceOperator) -> dict[str, Any]:
    return {"operator": op.name, "args": op.args(), "time": _now_utc()}


@dataclass(frozen=True)
class ScaleSwing:
    """Scale the hip roll oscillation about its cycle mean by k (0 <= k <= 2; the thesis: k <= 1)."""

    k: float
    name = "ScaleSwing"

    def __post_init__(self) -> None:
        if not 0.0 <= float(self.k) <= 2.0:
            raise ValueError(f"ScaleSwing k must be in [0, 2], got {self.k}")

    def args(self) -> dict[str, Any]:
        return {"k": float(self.k)}

    def apply(self, cycle: WalkCycle) -> WalkCycle:
        q = np.array(cycle.commands_rad, dtype=float)
        for side in "LR":
            hip, ankle = JOINT_INDEX[f"{side}HipRoll"], JOINT_INDEX[f"{side}AnkleRoll"]
            mean = q[:, hip].mean()
            new = mean + float(self.k) * (q[:, hip] - mean)
            q[:, ankle] -= new - q[:, hip]
            q[:, hip] = new
        return cycle.with_commands(q, _record(self))


@dataclass(frozen=True)
class ChangeFeetDistance:
    """Move the feet d_mm farther apart along Y (negative: closer), d/2 each."""

    d_mm: float
    name = "ChangeFeetDistance"

    def args(self) -> dict[str, Any]:
        return {"d_mm": float(self.d_mm)}

    def apply(self, cycle: WalkCycle) -> WalkCycle:
        half_m = float(self.d_mm) / 2000.0
        rows = []
        for row in cycle.commands_rad:
            left, right = feet_positions(row)
            rows.append(with_feet_positions(row, left + [0.0, half_m, 0.0], right - [0.0, half_m, 0.0]))
        return cycle.with_commands(np.array(rows), _record(self))


@dataclass(frozen=True)
class ChangeArms:
    """Raise (> 0) or lower (< 0) both arms by angle_rad in the Y-Z plane (shoulder roll)."""

    angle_rad: float
    name = "ChangeArms"

    def args(self) -> dict[str, Any]:
        return {"angle_rad": float(self.angle_rad)}

    def apply(self, cycle: WalkCycle) -> WalkCycle:
        q = np.array(cycle.commands_rad, dtype=float)
        for joint, sign in (("LShoulderRoll", 1.0), ("RShoulderRoll", -1.0)):
            j = JOINT_INDEX[joint]
            q[:, j] = np.clip(q[:, j] + sign * float(self.angle_rad), LOWER_RAD[j], UPPER_RAD[j])
        return cycle.with_commands(q, _record(self))


OPERATORS: dict[str, type] = {"ScaleSwing": ScaleSwing, "ChangeFeetDistance": ChangeFeetDistance,
                              "ChangeArms": ChangeArms}
# On the wire (TeacherCommandKind.ADVICE): action_code is the index here, params[0] the argument.
OPERATOR_CODES: tuple[type, ...] = tuple(OPERATORS[name] for name in ADVICE_OPERATORS)
# Bounds on one live advice step: a stray or hostile command must not fold the walk.
_ARGUMENT_LIMITS = {ScaleSwing: (0.5, 1.5), ChangeFeetDistance: (-20.0, 20.0), ChangeArms: (-0.3, 0.3)}


def advice_command_fields(op: AdviceOperator) -> tuple[int, tuple[float, ...]]:
    """(action_code, params) that carry ``op`` in a TeacherCommand of kind ADVICE."""
    return OPERATOR_CODES.index(type(op)), (float(next(iter(op.args().values()))),)


def operator_from_command(action_code: int, params: tuple[float, ...]) -> AdviceOperator:
    """The advice operator a TeacherCommand of kind ADVICE carries; ValueError if malformed."""
    if not 0 <= action_code < len(OPERATOR_CODES):
        raise ValueError(f"advice code {action_code}: allowed 0..{len(OPERATOR_CODES) - 1}")
    if len(params) != 1:
        raise ValueError(f"advice needs exactly one argument, got {len(params)}")
    cls = OPERATOR_CODES[action_code]
    lo, hi = _ARGUMENT_LIMITS[cls]
    if not lo <= params[0] <= hi:
        raise ValueError(f"{cls.name} argument {params[0]}: allowed {lo} .. {hi} per live step")
    return cls(float(params[0]))


def apply_advice(cycle: WalkCycle, operators: list[AdviceOperator]) -> WalkCycle:
    """Apply the operators in order (one A-OPI iteration per operator)."""
    for op in operators:
        cycle = op.apply(cycle)
    return cycle


def hip_roll_amplitude_rad(cycle: WalkCycle) -> dict[str, float]:
    """Half the peak-to-peak hip roll command per side (what ScaleSwing scales)."""
    out = {}
    for side in "LR":
        v = cycle.commands_rad[:, JOINT_INDEX[f"{side}HipRoll"]]
        out[side] = float((v.max() - v.min()) / 2.0)
    return out


def feet_distance_m(cycle: WalkCycle) -> float:
    """Mean over the cycle of the Y distance between the ankles (torso frame)."""
    from robot_side.walk.task_space import hip_position_m

    d = []
    for row in cycle.commands_rad:
        left, right = feet_positions(row)
        d.append((hip_position_m("L")[1] + left[1]) - (hip_position_m("R")[1] + right[1]))
    return float(np.mean(d))
