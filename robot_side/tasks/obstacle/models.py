"""The hand-coded destination point algorithms of thesis figs. 6.4, 6.5 and 6.6, one Model each.

Each model takes its level's state (``resolutions.f_state(level)``) and returns its level's
action (a slot index, or ``(angle_rad, distance_cm)`` at high); ``resolutions.f_action`` and
``resolutions.destination`` then do calculateGlobalPoint. The pseudo-code is followed line by
line; where the thesis leaves something open the choice is commented.
"""

from __future__ import annotations

import math

import numpy as np

from robot_side.link.field_geometry import N_SLOTS, SLOT_CENTRES_RAD
from robot_side.tasks.obstacle.resolutions import (
    DEST_DISTANCE_CM,
    HIGH,
    LOW,
    MEDIUM,
    RESOLUTION_SLOTS,
)

_GOAL_ANGLE = 2 * N_SLOTS + 1


class LowModel:
    """Fig. 6.4: forward if the middle slot is free, else slot 0, else slot 4.

    The text says the algorithm "favors the left direction ... if the leftmost slot (slot
    number 4) is free", but the figure tests slot 0 first; we follow the figure. With
    task_wire's numbering (slot 0 rightmost) that prefers the right.
    """

    level = LOW

    def pi_model(self, state: np.ndarray) -> np.ndarray:
        occupied = np.asarray(state, dtype=float)[:RESOLUTION_SLOTS[LOW]] > 0.5
        if not occupied[2]:
            slot = 2
        elif not occupied[0]:
            slot = 0
        else:
            slot = 4
        return np.array([float(slot)])


class MediumModel:
    """Fig. 6.5: the free slot closest to the goal slot (ties: the later, i.e. left, slot,
    as ``<=`` in the figure gives); slot 0 when every slot is occupied (the figure's
    initial closestSlot)."""

    level = MEDIUM

    def pi_model(self, state: np.ndarray) -> np.ndarray:
        n = RESOLUTION_SLOTS[MEDIUM]
        state = np.asarray(state, dtype=float)
        occupied = state[:n] > 0.5
        goal = int(state[n])
        closest, min_distance = 0, n
        for slot in range(n):
            if abs(goal - slot) <= min_distance and not occupied[slot]:
                min_distance = abs(goal - slot)
                closest = slot
        return np.array([float(closest)])


class HighModel:
    """Fig. 6.6: goal behind -> the end slot nearer the goal at 120 cm; otherwise the slot
    with the largest 0.25/0.5/0.25 weighted distance over slots 1..N-2, at that distance.

    When every weighted distance is 0 the figure leaves maxSlot unset; we take the middle
    slot at distance 0 (the robot stays and scans again).

    One deviation: the figure scans i = 1..N-2 and keeps the *first* maximum. With a 3 m
    sonar range many slots tie at the maximum on an open field, and the first is then the
    rightmost, sending the robot away from the goal; on the thesis's field the longest free
    slot was the one towards the goal (6.2: "it selects a destination point very close to
    the opponent goal"). We scan the same slots nearest-to-the-goal first, so only ties
    are decided differently: towards the goal.
    """

    level = HIGH

    def pi_model(self, state: np.ndarray) -> np.ndarray:
        state = np.asarray(state, dtype=float)
        dist = state[:N_SLOTS]
        goal_angle = state[_GOAL_ANGLE]
        angles = SLOT_CENTRES_RAD
        if goal_angle < -math.pi / 2 or goal_angle > math.pi / 2:
            if abs(angles[0] - goal_angle) < abs(angles[N_SLOTS - 1] - goal_angle):
                dest_angle = angles[0]
            else:
                dest_angle = angles[N_SLOTS - 1]
            return np.array([dest_angle, DEST_DISTANCE_CM])
        max_dist, max_slot = 0.0, N_SLOTS // 2
        for i in _scan_order(goal_angle):
            distance = 0.25 * dist[i - 1] + 0.5 * dist[i] + 0.25 * dist[i + 1]
            if distance > max_dist:
                max_dist, max_slot = distance, i
        return np.array([angles[max_slot], max_dist])


def _scan_order(goal_angle: float) -> list[int]:
    """Slots 1..N-2, nearest to the goal's bearing first (ties: the right one first)."""
    return sorted(range(1, N_SLOTS - 1), key=lambda i: (abs(SLOT_CENTRES_RAD[i] - goal_angle), i))


MODELS = (LowModel, MediumModel, HighModel)


def model_for(level: int):
    return MODELS[level]()
