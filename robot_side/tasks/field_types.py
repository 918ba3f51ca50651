"""What a soccer-field task sees and does: the shared vocabulary of the task domains.

Field frame (SPL, thesis appendix A): origin at the centre spot, x towards the opponent
goal, y to the left, metres and radians; a heading of 0 faces the opponent goal.
Free-space slots (thesis 5.2.1): 15 slots of 12 degrees over the 180 degrees in front of
the robot; slot 0 is the rightmost (bearings -90..-78 deg), slot 14 the leftmost
(+78..+90 deg), so slot i's centre bearing is ``SLOT_CENTRES_RAD[i]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FIELD_LENGTH_M = 6.0
FIELD_WIDTH_M = 4.0
GOAL_WIDTH_M = 1.4
OPPONENT_GOAL_X_M = FIELD_LENGTH_M / 2
OWN_GOAL_X_M = -FIELD_LENGTH_M / 2

N_SLOTS = 15
SLOT_WIDTH_RAD = math.radians(12.0)
SLOT_CENTRES_RAD = np.array([math.radians(-84.0 + 12.0 * i) for i in range(N_SLOTS)])
# The visual sonar sees no farther than this; a free slot reads this distance.
MAX_FREE_DISTANCE_M = 3.0

# The robot as in thesis 7.1: a holonomic base no faster than this.
MAX_SPEED_MPS = 0.10


@dataclass(frozen=True)
class Pose2D:
    x_m: float
    y_m: float
    theta_rad: float

    def as_array(self) -> np.ndarray:
        return np.array([self.x_m, self.y_m, self.theta_rad])


@dataclass(frozen=True)
class FreeSpace:
    """The perceived free-space model (thesis 5.3): per slot the distance to the nearest
    obstacle or ``MAX_FREE_DISTANCE_M``, and whether the slot points at the opponent goal.

    Attributes:
        distances_m: (15,) per-slot free distance, slot 0 rightmost.
        goal_flags: (15,) bool, the slot faces the opponent goal (from the believed pose).
        goal_distance_m: believed distance from the robot to the opponent goal centre.
    """

    distances_m: np.ndarray
    goal_flags: np.ndarray
    goal_distance_m: float

    def state_vector(self) -> np.ndarray:
        """The thesis's S = <dist_1..dist_15, goal_1..goal_15> (distances in cm as there)."""
        return np.concatenate([self.distances_m * 100.0, self.goal_flags.astype(float)])


@dataclass(frozen=True)
class Perception:
    """What the robot believes at a decision point (never ground truth).

    Attributes:
        free_space: the condensed free-space model.
        believed_pose: self-localisation (ground truth plus noise).
        ball_relative: (distance_m, bearing_rad) of the ball from the believed pose, or None.
    """

    free_space: FreeSpace
    believed_pose: Pose2D
    ball_relative: tuple[float, float] | None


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
