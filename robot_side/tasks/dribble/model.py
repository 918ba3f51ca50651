"""The Model of the dribbling task (thesis 5.2.2, 5.5): figs. 5.4 and 5.5 as written.

First level (fig. 5.4): Shoot unless the goal is behind the robot or some goal-facing slot's
distance differs from the goal distance by more than Gamma x goalDist (Gamma = 0.5): then
the path is "occupied" and the robot dribbles.

Second level (fig. 5.5): with the goal behind (|goalAngle| > pi/2), the end slot whose
direction is closer to the goal's; otherwise the inner slot (1..N-2) with the largest
0.25 / 0.5 / 0.25 weighted distance of itself and its neighbours. The comparison is strict
(``>``), so of equal scores the rightmost slot wins: that is the hand-coded algorithm's
bias to the right the thesis reports for its symmetric Case 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_side.link.field_geometry import N_SLOTS, SLOT_CENTRES_RAD
from robot_side.link.task_wire import ACTION_DRIBBLE, ACTION_SHOOT
from robot_side.tasks.dribble.state import DribbleState
from robot_side.common.validation import check_fields, ranged

# First-level actions A_first = {Shoot, Dribble}, as codes in the database's action vectors.
SHOOT = ACTION_SHOOT
DRIBBLE = ACTION_DRIBBLE
ACTION_NAMES = {SHOOT: "shoot", DRIBBLE: "dribble"}

# The thesis's coefficient for the free distance relative to the goal distance.
GAMMA = 0.5


def goal_slots(state: DribbleState) -> np.ndarray:
    """getGoalSlots(): indices of the slots flagged as facing the opponent goal."""
    return np.flatnonzero(np.asarray(state.goal_flags, dtype=bool))


def goal_behind(goal_angle_rad: float) -> bool:
    return goal_angle_rad < -math.pi / 2 or goal_angle_rad > math.pi / 2


@dataclass(frozen=True)
class DribbleModel:
    """pi_model for both decision levels (figs. 5.4 and 5.5)."""

    gamma: float = ranged(GAMMA, 0.0, 1.0, "factor")

    def __post_init__(self) -> None:
        check_fields(self)

    def select_action(self, state: DribbleState) -> int:
        """Fig. 5.4: SHOOT or DRIBBLE."""
        goal_dist = float(state.goal_distance_cm)
        if goal_behind(state.goal_angle_rad):
            return DRIBBLE
        slots = goal_slots(state)
        # Thesis 5.2.2: "or none of the free-space slots face the opponent goal" -> Dribble.
        # (The figure's loop would fall through to Shoot; in front, some slot always faces it.)
        if slots.size == 0:
            return DRIBBLE
        for i in slots:
            dist_diff = abs(goal_dist - float(state.distances_cm[i]))
            if dist_diff > self.gamma * goal_dist:
                return DRIBBLE
        return SHOOT

    def select_direction(self, state: DribbleState) -> int:
        """Fig. 5.5: the dribble direction as a slot index dir (angle ``SLOT_CENTRES_RAD[dir]``)."""
        goal_angle = float(state.goal_angle_rad)
        angles = SLOT_CENTRES_RAD
        if goal_behind(goal_angle):
            if abs(angles[0] - goal_angle) < abs(angles[N_SLOTS - 1] - goal_angle):
                return 0
            return N_SLOTS - 1
        d = np.asarray(state.distances_cm, dtype=float)
        max_dist = 0.0
        max_slot = None
        for slot in range(1, N_SLOTS - 1):
            distance = 0.25 * d[slot - 1] + 0.5 * d[slot] + 0.25 * d[slot + 1]
            if distance > max_dist:
                max_dist = distance
                max_slot = slot
        # All slots blocked at 0 cm: the figure leaves maxSlot unset; go straight ahead.
        return N_SLOTS // 2 if max_slot is None else max_slot

    def pi_model(self, state: DribbleState) -> tuple[int, int | None]:
        """(first-level action, dribble direction slot or None for Shoot)."""
        action = self.select_action(state)
        return action, (self.select_direction(state) if action == DRIBBLE else None)
