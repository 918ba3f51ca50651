"""The footstep plan for walking forward at a constant speed, and the ZMP reference it implies.

Time layout (all in ticks of the control period so the walk cycle is a whole number of ticks):

    [0, stand)                 both feet down, ZMP between the feet
    [stand, stand + ds)        initial double support: ZMP moves onto the left foot
    step i, from walk_start + i * step:
        [0, ss)                single support on the support foot (left for even i), the other
                               foot swings forward
        [ss, step)             double support: ZMP moves to the foot that just landed

One walk cycle (thesis 4.2) is two steps: single support left, double support, single support
right, double support. Step i moves its swing foot to x = (i + 1) * step_length.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from robot_side.common.validation import ConfigError, check_fields, ranged

LEFT, RIGHT = 0, 1


@dataclass(frozen=True)
class GaitParams:
    """The engine's gait; ticks are control periods.

    Attributes:
        period_s: control period (the Nao's 20 ms).
        step_ticks: ticks per step; a walk cycle is two steps (26 -> 52 ticks, 1.04 s).
        double_support_ticks: ticks of each double support phase.
        stand_ticks: ticks standing before the first weight shift.
        step_length_m: forward distance between consecutive footprints.
        foot_half_width_m: lateral distance of each sole centre from the walk line.
        swing_height_m: apex height of the swinging sole.
        zmp_inset_y_m: the ZMP reference sits this far inside the sole centre line.
        zmp_offset_x_m: the ZMP reference sits this far ahead of the ankle.
    """

    period_s: float = ranged(0.02, 0.0, None, "s", low_open=True)
    step_ticks: int = ranged(26, 2, None, "ticks")
    double_support_ticks: int = ranged(6, 1, None, "ticks, fewer than step_ticks")
    stand_ticks: int = ranged(40, 0, None, "ticks")
    step_length_m: float = 0.05
    foot_half_width_m: float = 0.05
    swing_height_m: float = 0.02
    zmp_inset_y_m: float = 0.01
    zmp_offset_x_m: float = 0.01

    def __post_init__(self) -> None:
        check_fields(self)
        if self.double_support_ticks >= self.step_ticks:
            raise ConfigError(f"GaitParams: double_support_ticks = {self.double_support_ticks}: must be fewer than "
                              f"step_ticks ({self.step_ticks}), a step has a single support too")

    @property
    def cycle_ticks(self) -> int:
        return 2 * self.step_ticks

    @property
    def walk_start_tick(self) -> int:
        """The tick the first single support (on the left foot) begins: walk-cycle phase 0."""
        return self.stand_ticks + self.double_support_ticks

    @property
    def speed_mps(self) -> float:
        return self.step_length_m / (self.step_ticks * self.period_s)

    def as_dict(self) -> dict:
        return asdict(self)


def _smooth(tau: float) -> float:
    """0 -> 1 with zero slope at both ends."""
    tau = min(max(tau, 0.0), 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * tau)


class FootstepPlan:
    """Foot positions and the ZMP reference as functions of the tick (an endless straight walk)."""

    def __init__(self, params: GaitParams) -> None:
        self.params = params

    def _foot_y(self, foot: int) -> float:
        return self.params.foot_half_width_m * (1.0 if foot == LEFT else -1.0)

    def footprint_x(self, foot: int, steps_done: int) -> float:
        """x of ``foot`` after ``steps_done`` completed steps."""
        # Step i swings the right foot when i is even and lands it at (i + 1) * L.
        last = steps_done - 1
        if (last % 2 == 0) != (foot == RIGHT):
            last -= 1
        return 0.0 if last < 0 else (last + 1) * self.params.step_length_m

    def _zmp_point(self, foot: int, steps_done: int) -> np.ndarray:
        p = self.params
        inset = -p.zmp_inset_y_m if foot == LEFT else p.zmp_inset_y_m
        return np.array([self.footprint_x(foot, steps_done) + p.zmp_offset_x_m, self._foot_y(foot) + inset])

    def zmp_ref(self, tick: int) -> np.ndarray:
        """The ZMP reference (x, y) at ``tick``."""
        p = self.params
        if tick < p.stand_ticks:
            return np.array([p.zmp_offset_x_m, 0.0])
        if tick < p.walk_start_tick:
            a = _smooth((tick - p.stand_ticks) / p.double_support_ticks)
            return (1 - a) * np.array([p.zmp_offset_x_m, 0.0]) + a * self._zmp_point(LEFT, 0)
        i, k = divmod(tick - p.walk_start_tick, p.step_ticks)
        support = LEFT if i % 2 == 0 else RIGHT
        ss = p.step_ticks - p.double_support_ticks
        here = self._zmp_point(support, i)
        if k < ss:
            return here
        a = _smooth((k - ss) / p.double_support_ticks)
        return (1 - a) * here + a * self._zmp_point(1 - support, i + 1)

    def zmp_window(self, tick: int, count: int) -> np.ndarray:
        """p_ref(tick .. tick + count - 1), shape (count, 2)."""
        return np.array([self.zmp_ref(tick + j) for j in range(count)])

    def feet(self, tick: int) -> tuple[np.ndarray, np.ndarray, int | None]:
        """Sole-frame positions (below the ankles) (left, right), each (3,) in the walk frame, and the swing foot."""
        p = self.params
        out = [np.array([0.0, self._foot_y(LEFT), 0.0]), np.array([0.0, self._foot_y(RIGHT), 0.0])]
        if tick < p.walk_start_tick:
            return out[0], out[1], None
        i, k = divmod(tick - p.walk_start_tick, p.step_ticks)
        ss = p.step_ticks - p.double_support_ticks
        swing_foot = RIGHT if i % 2 == 0 else LEFT
        for foot in (LEFT, RIGHT):
            out[foot][0] = self.footprint_x(foot, i)
        if k >= ss:
            out[swing_foot][0] = self.footprint_x(swing_foot, i + 1)
            return out[0], out[1], None
        # Swing over the single support phase; +1 so the foot leaves on the first tick and
        # is down on the last one.
        tau = (k + 1) / ss
        x0, x1 = self.footprint_x(swing_foot, i), self.footprint_x(swing_foot, i + 1)
        out[swing_foot][0] = x0 + (x1 - x0) * _smooth(tau)
        out[swing_foot][2] = p.swing_height_m * 0.5 * (1.0 - np.cos(2.0 * np.pi * tau))
        return out[0], out[1], swing_foot
