"""The named field setups of the thesis's experiments: the one home of where things stand.

Obstacle avoidance (table 6.1 / fig. 6.9: an empty field, one obstacle on the centre, three
around the centre circle; fig. 7.3: two configurations of three obstacles each) and ball
dribbling (table 5.1's three cases: obstacles, the ball and the robot's start). Robots are
0.3 m squares, boxes larger; field frame of :mod:`robot_side.link.task_wire`, metres.

The experiments (``tools.experiments.obstacle``, ``tools.experiments.dribble``), ``mrmc task``
and the tests all take their setups from here; a world is then built from a setup by the
caller (``sim_bridge.field.world.FieldWorld``, named in a lazy table on the robot's side).
"""

from __future__ import annotations

from dataclasses import dataclass

from robot_side.link.field_geometry import Obstacle, Pose2D


def _robot(x: float, y: float) -> Obstacle:
    return Obstacle(x, y, 0.3, 0.3, "robot")


def _box(x: float, y: float, sx: float, sy: float) -> Obstacle:
    return Obstacle(x, y, sx, sy, "box")


# -- obstacle avoidance (chapters 6, 7) ----------------------------------------------------------
OBSTACLE_CONFIGS: dict[str, tuple[Obstacle, ...]] = {
    "empty": (),
    "one_centre": (_box(0.0, 0.0, 0.5, 0.5),),
    "three_circle": (_box(-0.7, 0.1, 0.5, 0.5), _robot(0.3, 0.6), _box(0.4, -0.55, 0.5, 0.4)),
    "config_a": (_box(-1.2, -0.1, 0.4, 0.8), _robot(0.0, 0.55), _box(1.0, -0.3, 0.5, 0.7)),
    "config_b": (_box(-0.9, 0.5, 0.5, 0.6), _box(-0.9, -0.55, 0.5, 0.6), _robot(0.9, 0.1)),
}
TABLE_6_1_CONFIGS: tuple[str, ...] = ("empty", "one_centre", "three_circle")
FIGURE_7_4_CONFIGS: tuple[str, ...] = ("config_a", "config_b")


# -- ball dribbling (chapter 5) ------------------------------------------------------------------
@dataclass(frozen=True)
class DribbleCase:
    """One obstacle configuration of table 5.1."""

    name: str
    obstacles: tuple[Obstacle, ...]
    ball_xy_m: tuple[float, float]
    robot_pose: Pose2D
    description: str


_START = Pose2D(-2.0, 0.0, 0.0)
_BALL = (-0.4, 0.0)
CASES: dict[str, DribbleCase] = {
    "case1": DribbleCase("case1", (Obstacle(0.5, 0.34), Obstacle(0.5, -0.34), Obstacle(1.2, 1.1)), _BALL, _START,
                         "narrow corridor between two centre-circle robots; third at penalty mark / box corner"),
    "case2": DribbleCase("case2", (Obstacle(0.4, 0.0), Obstacle(0.5, -0.8), Obstacle(1.6, 0.75)), _BALL, _START,
                         "shot blocked; asymmetric: dribble left (towards the farther robot), then shoot"),
    "case3": DribbleCase("case3", (Obstacle(0.4, 0.0), Obstacle(1.4, 0.8), Obstacle(1.4, -0.8)), _BALL, _START,
                         "shot blocked; symmetric: teacher biases to left, then shoot"),
}
