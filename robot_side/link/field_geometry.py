"""The field's geometry: its frame, the free-space slots' bearings, poses, obstacles and the truth.

Both sides speak it: the task robot (its perception and decisions), the simulated field
(``sim_bridge.field``), the teacher console and the scripted task teachers
(``teleop.teachers``); it imports nothing of the project, so teleop may import it
(tests/test_layering.py).

**The field frame** (SPL, thesis appendix A): origin at the centre spot, x towards the
opponent goal, y to the left, metres and radians; a heading of 0 faces the opponent goal.

**The free-space slots** (thesis 5.2.1): 15 slots of 12 degrees over the 180 degrees in front
of the robot; slot 0 is the rightmost (bearings -90..-78 deg), slot 14 the leftmost
(+78..+90 deg), so slot i's centre bearing is ``SLOT_CENTRES_RAD[i]``.

**Angles** are wrapped one way everywhere: :func:`wrap_angle`, to [-pi, pi).

**The field's truth** (:class:`FieldTruth`: the true robot pose, ball and obstacles) is what a
person standing at the field sees. The robot never reads it: only the world that makes it,
the scripted teachers that judge with it and the experiments that score with it do
(tests/test_layering.py checks that no robot_side module but this one names it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# -- the field frame ----------------------------------------------------------------------
FIELD_LENGTH_M = 6.0
FIELD_WIDTH_M = 4.0
GOAL_WIDTH_M = 1.4
OPPONENT_GOAL_X_M = FIELD_LENGTH_M / 2
OWN_GOAL_X_M = -FIELD_LENGTH_M / 2

# The obstacle-avoidance task's target area (thesis 6.1): within 1 m of the opponent goal's centre.
GOAL_CENTRE_XY_M = (OPPONENT_GOAL_X_M, 0.0)
GOAL_REACHED_M = 1.0

# -- the free-space slots -----------------------------------------------------------------
N_SLOTS = 15
SLOT_WIDTH_RAD = math.radians(12.0)
SLOT_CENTRES_RAD = np.array([math.radians(-84.0 + 12.0 * i) for i in range(N_SLOTS)])


@dataclass(frozen=True)
class Pose2D:
    x_m: float
    y_m: float
    theta_rad: float

    def as_array(self) -> np.ndarray:
        return np.array([self.x_m, self.y_m, self.theta_rad])


@dataclass(frozen=True)
class Obstacle:
    """A box or a standing robot on the field (a robot is a 0.3 x 0.3 m footprint)."""

    x_m: float
    y_m: float
    size_x_m: float = 0.3
    size_y_m: float = 0.3
    kind: str = "robot"


@dataclass(frozen=True)
class FieldTruth:
    """Ground truth for metrics and scripted teachers; controllers never read it."""

    robot_pose: Pose2D
    ball_xy_m: tuple[float, float]
    obstacles: tuple[Obstacle, ...]
    ball_in_opponent_goal: bool
    ball_in_own_goal: bool
    ball_out: bool
    collided: bool


def wrap_angle(theta_rad: float) -> float:
    """``theta_rad`` wrapped to [-pi, pi): pi and -pi both give -pi, so do 3 pi and -3 pi.

    One formula, ``(theta + pi) mod 2 pi - pi`` (Python's float modulo; a numpy float or array
    works alike). Its rounding, documented because tests pin it: an angle within an ulp of an
    odd multiple of pi may land on the other end (``pi - 4.4e-16`` gives -pi, ``-pi - 4.4e-16``
    gives +pi), so every result lies in [-pi, pi]; ``theta + pi`` rounds to theta's ulp and
    ``2 * math.pi`` is not 2 pi exactly, so a large angle carries an error of up to about
    ``abs(theta) * 2e-16`` (1e6 rad: 2e-10 rad).
    """
    return (theta_rad + math.pi) % (2 * math.pi) - math.pi


def goal_bearing_rad(pose: Pose2D) -> float:
    """Bearing of the opponent goal centre from ``pose``, relative to its heading."""
    return wrap_angle(math.atan2(-pose.y_m, OPPONENT_GOAL_X_M - pose.x_m) - pose.theta_rad)


def goal_distance_m(pose: Pose2D) -> float:
    """Distance from ``pose`` to the opponent goal centre."""
    return math.hypot(OPPONENT_GOAL_X_M - pose.x_m, pose.y_m)


def goal_flags(pose: Pose2D) -> np.ndarray:
    """(15,) bool: slot i's 12-degree arc intersects the opponent goal mouth seen from ``pose``."""
    half = GOAL_WIDTH_M / 2
    a_right = math.atan2(-half - pose.y_m, OPPONENT_GOAL_X_M - pose.x_m)
    a_left = math.atan2(half - pose.y_m, OPPONENT_GOAL_X_M - pose.x_m)
    lo = wrap_angle(a_right - pose.theta_rad)
    hi = lo + (a_left - a_right) % (2 * math.pi)
    slot_lo = SLOT_CENTRES_RAD - SLOT_WIDTH_RAD / 2
    slot_hi = SLOT_CENTRES_RAD + SLOT_WIDTH_RAD / 2
    return (slot_hi > lo) & (slot_lo < hi)


def goal_reached(pose: Pose2D) -> bool:
    """``pose`` is inside the obstacle task's target area."""
    return math.hypot(pose.x_m - GOAL_CENTRE_XY_M[0], pose.y_m - GOAL_CENTRE_XY_M[1]) < GOAL_REACHED_M
