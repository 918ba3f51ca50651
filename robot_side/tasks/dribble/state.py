"""The dribbling state (thesis 5.2.1, 5.6.2): S = <dist_1..dist_15, goal_1..goal_15>.

Distances are in centimetres as in the thesis (the free-space model's integers); the goal
flags are 0/1. The believed goal distance and bearing are not part of S (the similarity of
fig. 5.6 reads only S), but the model's fig. 5.4 needs them, so :class:`DribbleState`
carries them next to S.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_side.link.field_geometry import N_SLOTS, OPPONENT_GOAL_X_M, SLOT_CENTRES_RAD, wrap_angle
from robot_side.link.task_wire import Perception

STATE_DIM = 2 * N_SLOTS
STATE_NAMES: tuple[str, ...] = tuple(f"dist_{i + 1}_cm" for i in range(N_SLOTS)) + tuple(
    f"goal_{i + 1}" for i in range(N_SLOTS))


@dataclass(frozen=True)
class DribbleState:
    """What the dribbling decisions read at a decision point.

    Attributes:
        distances_cm: (15,) free distance per slot, slot 0 rightmost.
        goal_flags: (15,) bool, the slot points at the opponent goal.
        goal_distance_cm: believed distance to the opponent goal centre (getGoalDist()).
        goal_angle_rad: believed bearing of the goal centre from the robot's heading,
            in [-pi, pi) (getGoalAngle(); ``wrap_angle``); 0 is straight ahead, positive to the left.
    """

    distances_cm: np.ndarray
    goal_flags: np.ndarray
    goal_distance_cm: float
    goal_angle_rad: float

    def vector(self) -> np.ndarray:
        """S as a (30,) float vector (the database's state)."""
        return state_vector(self.distances_cm, self.goal_flags)

    @property
    def slot_angles_rad(self) -> np.ndarray:
        return SLOT_CENTRES_RAD


def state_vector(distances_cm: np.ndarray, goal_flags: np.ndarray) -> np.ndarray:
    d = np.asarray(distances_cm, dtype=float).reshape(N_SLOTS)
    g = np.asarray(goal_flags, dtype=bool).reshape(N_SLOTS)
    return np.concatenate([d, g.astype(float)])


def split_vector(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distances_cm (15,), goal_flags (15,) bool) of a state vector S."""
    s = np.asarray(s, dtype=float).reshape(STATE_DIM)
    return s[:N_SLOTS], s[N_SLOTS:] > 0.5


def from_perception(perception: Perception) -> DribbleState:
    """The state at a decision point, from what the robot believes (never ground truth)."""
    fs = perception.free_space
    pose = perception.believed_pose
    bearing = math.atan2(0.0 - pose.y_m, OPPONENT_GOAL_X_M - pose.x_m)
    return DribbleState(
        distances_cm=np.asarray(fs.distances_m, dtype=float) * 100.0,
        goal_flags=np.asarray(fs.goal_flags, dtype=bool).copy(),
        goal_distance_cm=float(fs.goal_distance_m) * 100.0,
        goal_angle_rad=wrap_angle(bearing - pose.theta_rad),
    )
