"""Which live advice commands the walk takes: the lease, the deadman, and bounds.

An advice operator changes the cycle the robot walks for the rest of the session, so it is
held to more than a correction is (a correction lasts one tick):

- only from the lease holder, and only while its deadman is held (the same rules as a
  correction: a teacher who has let go advises nothing);
- de-duplicated by the sender's sequence (a re-sent command applies once);
- rate-limited: at most one every ``min_interval_ms``;
- bounded in total: each operator's cumulative change against the cycle the daemon started
  with stays inside the configured range (the product of ScaleSwing factors, the sum of
  ChangeFeetDistance millimetres, the sum of ChangeArms radians), so ten ScaleSwing(1.5) are
  not a 57x swing;
- the cycle it produces must be finite and inside the joint limits, or it is refused.

Every refusal is counted by reason (:data:`ADVICE_REFUSALS`).
"""

from __future__ import annotations

import numpy as np

from robot_side.link import wire
from robot_side.config import AdviceConfig
from robot_side.nao_model.body import LOWER_RAD, UPPER_RAD
from robot_side.walk.advice import (
    AdviceOperator,
    ChangeArms,
    ChangeFeetDistance,
    ScaleSwing,
    operator_from_command,
)
from robot_side.walk.cycle import WalkCycle

ADVICE_REFUSALS = ("stopped", "not_lease_holder", "duplicate", "deadman", "malformed", "rate", "bound", "bad_cycle")
_HALF_SEQ = 1 << 31
_SEQ_MOD = 1 << 32
# Joint limits are compared with this slack (float32 round trips of a cycle file).
_LIMIT_SLACK_RAD = 1e-6


class AdviceGate:
    """Judges advice commands; :meth:`judge` then :meth:`check_cycle`, then :meth:`commit`."""

    def __init__(self, bounds: AdviceConfig) -> None:
        self.bounds = bounds
        self.refused: dict[str, int] = {}
        self.swing_scale = 1.0
        self.feet_distance_mm = 0.0
        self.arm_angle_rad = 0.0
        self._last_seq: dict[tuple[int, int], int] = {}
        self._last_applied_ns: int | None = None

    def _refuse(self, reason: str) -> None:
        self.refused[reason] = self.refused.get(reason, 0) + 1

    def _totals_after(self, op: AdviceOperator) -> tuple[float, float, float]:
        s, d, a = self.swing_scale, self.feet_distance_mm, self.arm_angle_rad
        if isinstance(op, ScaleSwing):
            s *= float(op.k)
        elif isinstance(op, ChangeFeetDistance):
            d += float(op.d_mm)
        elif isinstance(op, ChangeArms):
            a += float(op.angle_rad)
        return s, d, a

    def judge(self, command: wire.TeacherCommand, *, lease_holder: int | None, deadman: bool,
              now_ns: int, stopped: bool = False) -> tuple[AdviceOperator | None, str | None]:
        """(operator, None) if the command may be applied, else (None, refusal reason)."""
        reason = "stopped" if stopped else self._judge(command, lease_holder=lease_holder, deadman=deadman,
                                                       now_ns=now_ns)
        if isinstance(reason, str):
            self._refuse(reason)
            return None, reason
        return reason, None

    def _judge(self, command: wire.TeacherCommand, *, lease_holder: int | None, deadman: bool,
               now_ns: int) -> AdviceOperator | str:
        if lease_holder is None or command.sender_id != lease_holder:
            return "not_lease_holder"
        # Per run of the sender (its session): a restarted teacher's sequence starts over.
        run = (command.sender_id, command.session)
        last = self._last_seq.get(run)
        if last is not None:
            diff = (command.sequence - last) % _SEQ_MOD
            if diff == 0 or diff >= _HALF_SEQ:
                return "duplicate"
        self._last_seq[run] = command.sequence
        if not deadman:
            return "deadman"
        try:
            op = operator_from_command(command.action_code, command.params)
        except ValueError:
            return "malformed"
        b = self.bounds
        if self._last_applied_ns is not None and now_ns - self._last_applied_ns < b.min_interval_ms * 1e6:
            return "rate"
        s, d, a = self._totals_after(op)
        if not (b.swing_scale_min <= s <= b.swing_scale_max and b.feet_distance_min_mm <= d <= b.feet_distance_max_mm
                and b.arm_angle_min_rad <= a <= b.arm_angle_max_rad):
            return "bound"
        return op

    def check_cycle(self, cycle: WalkCycle) -> bool:
        """A revised cycle may be played: finite and inside every joint's limits. Counts a refusal."""
        q = np.asarray(cycle.commands_rad, dtype=float)
        ok = bool(np.all(np.isfinite(q)) and np.all(q >= LOWER_RAD - _LIMIT_SLACK_RAD)
                  and np.all(q <= UPPER_RAD + _LIMIT_SLACK_RAD))
        if not ok:
            self._refuse("bad_cycle")
        return ok

    def commit(self, op: AdviceOperator, now_ns: int) -> None:
        """The operator was applied: count it towards the totals and the rate limit."""
        self.swing_scale, self.feet_distance_mm, self.arm_angle_rad = self._totals_after(op)
        self._last_applied_ns = now_ns

    @property
    def refused_total(self) -> int:
        return sum(self.refused.values())
