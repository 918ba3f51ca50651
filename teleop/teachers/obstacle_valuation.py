"""What a walk is worth to the scripted obstacle teacher: a pure function of the situation and the action.

The teacher simulates an action on the truth with its planner
(:mod:`~teleop.teachers.obstacle_planner`): where the robot will really end (the relative
action executed from the true pose), whether the straight walk there is clear, and the drop in
cost-to-go it makes; a walk that touches an obstacle is worth ``-collision_cost_m``. The same
function values a correction in every situation it would be reused in
(:func:`situation_values`); nothing here keeps state.

Simulating the robot needs its algorithms (how a level's state, action and model are
computed): the teacher's side imports nothing of the robot's task code, so whoever runs the
session hands them over as a :class:`RobotAlgorithms`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from robot_side.link.field_geometry import FieldTruth, Obstacle, Pose2D, goal_reached
from robot_side.link.task_wire import Perception
from teleop.teachers.obstacle_planner import FieldPlanner, into_target_area

Situation = tuple[FieldTruth, Perception]


@dataclass(frozen=True)
class RobotAlgorithms:
    """How the obstacle robot decides, for the teacher to simulate it.

    Attributes:
        resolutions: the resolutions' functions and constants (``robot_side.tasks.obstacle.
            resolutions``: f_state, f_action, finest_state, high_state, destination,
            free_distance_cm, clip_to_free_space, boolean_similarity, high_similarity,
            CORRECTION_THRESHOLDS, REUSE_MARGIN_CM).
        model_for: a level's model (``robot_side.tasks.obstacle.models.model_for``; its
            ``pi_model(level_state)`` is the model's level action).
    """

    resolutions: Any
    model_for: Callable[[int], Any]


def end_point(robot: RobotAlgorithms, truth: FieldTruth, finest_action: np.ndarray) -> tuple[float, float]:
    """Where the robot really ends (without motion noise): the destination is planned
    from the belief, but the walk to it is commanded in the robot's own frame
    (``walk_to``), so the relative action (bearing, distance) is executed from the *true*
    pose and heading. (Applying the believed field displacement to the true position
    instead would turn every walk by the heading error, up to 14 degrees at heavy
    uncertainty: the teacher would accept and give actions for a walk the robot does
    not make.)"""
    return robot.resolutions.destination(truth.robot_pose, finest_action)


def walk_value(robot: RobotAlgorithms, planner: FieldPlanner, truth: FieldTruth, finest_action: np.ndarray, *,
               config: Any, waypoint: bool = False, ends_in_target: bool = False) -> float:
    """What the walk is worth, simulated on ``truth`` with ``planner`` (its obstacles): the drop in
    true cost-to-go (m) when the straight walk to where the robot will really end is clear,
    ``-collision_cost_m`` when it touches an obstacle (the trial would end there).
    ``waypoint``: an end point closer than ``waypoint_clearance_m`` to an obstacle costs
    ``waypoint_cost_m`` more (the next decision starts there: a destination the teacher
    gives should be a safe waypoint, not one from which the next step bumps).
    ``ends_in_target``: the walk ends where it enters the target area (the trial is done
    there). Off for the teacher's judgement of the remembered situations, which was
    measured without it (turned on there it changes the single-resolution sessions:
    low M+C 89.6 -> 73.9 %, seed 0); on for the look-alikes, a third of which lie within
    a long walk of the goal. ``config``: the teacher's (robot_radius_m, clearance_m,
    collision_cost_m, waypoint_clearance_m, waypoint_cost_m)."""
    pl = planner
    true = truth.robot_pose
    x1, y1 = end_point(robot, truth, finest_action)
    if ends_in_target:
        x1, y1 = into_target_area(true.x_m, true.y_m, x1, y1)
    radius = config.robot_radius_m + config.clearance_m
    if not pl.segment_clear(true.x_m, true.y_m, x1, y1, radius_m=radius):
        return -config.collision_cost_m
    start = pl.cost_at(true.x_m, true.y_m)
    end = 0.0 if goal_reached(Pose2D(x1, y1, 0.0)) else pl.cost_at(x1, y1)
    if not math.isfinite(end):
        return -config.collision_cost_m
    if not math.isfinite(start):
        start = end + math.hypot(x1 - true.x_m, y1 - true.y_m)
    value = start - end
    if waypoint and end > 0.0 and pl.clearance(np.array([x1]), np.array([y1]))[0] < config.waypoint_clearance_m:
        value -= config.waypoint_cost_m
    return value


def situation_values(robot: RobotAlgorithms, level: int, level_action: np.ndarray | None,
                     situations: Sequence[Situation], *,
                     planner: Callable[[Sequence[Obstacle]], FieldPlanner], config: Any,
                     reuse: Callable[[Perception, np.ndarray | None], np.ndarray | None] | None = None,
                     ends_in_target: bool = False) -> np.ndarray:
    """:func:`walk_value` (as a waypoint) of a level action in each of ``situations`` (a
    correction is reused in each of them). ``reuse(perception, action)`` gives the action as
    reuse would execute it there (None: the model acts there instead, valued as such);
    ``level_action`` None without ``reuse``: the level's model. ``planner(obstacles)`` gives
    the planner of a situation's field."""
    R = robot.resolutions
    out = np.empty(len(situations))
    for k, (truth, perception) in enumerate(situations):
        a = level_action if reuse is None else reuse(perception, level_action)
        if a is None:
            z = R.f_state(level)(R.finest_state(perception))
            a = robot.model_for(level).pi_model(z)
        out[k] = walk_value(robot, planner(truth.obstacles), truth, R.f_action(level)(a), config=config,
                            waypoint=True, ends_in_target=ends_in_target)
    return out
