"""The field's solid geometry (thesis appendix A): goals, walls, obstacles as axis-aligned boxes.

Field frame of :mod:`robot_side.link.task_wire`. A 6 x 4 m field inside a 7.4 x 5.4 m carpet, goals
1.4 m wide (inner post to inner post) at x = +-3 m with 0.1 m square posts, a 0.4 m deep goal
frame, low walls at the carpet edge; obstacles are 0.5 m tall boxes (a standing robot is a
0.3 x 0.3 m one). :func:`clearance_m` is the one distance-to-solids every contact test uses
(the robot's motion, the ball's bounces, the scripted teachers' planners).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robot_side.link.field_geometry import (
    FIELD_LENGTH_M,
    FIELD_WIDTH_M,
    GOAL_WIDTH_M,
    OPPONENT_GOAL_X_M,
    OWN_GOAL_X_M,
    Obstacle,
)

CARPET_MARGIN_M = 0.7  # green carpet beyond the field lines (SPL 2009)
CARPET_HALF_LENGTH_M = FIELD_LENGTH_M / 2 + CARPET_MARGIN_M
CARPET_HALF_WIDTH_M = FIELD_WIDTH_M / 2 + CARPET_MARGIN_M
GOAL_POST_SIZE_M = 0.10
GOAL_DEPTH_M = 0.40
GOAL_HEIGHT_M = 0.80
WALL_THICKNESS_M = 0.05
WALL_HEIGHT_M = 0.30
OBSTACLE_HEIGHT_M = 0.50
# The SPL penalty area (0.6 m deep, 2.2 m wide): random obstacles keep out of it.
GOAL_AREA_DEPTH_M = 0.6
GOAL_AREA_HALF_WIDTH_M = 1.1

ROBOT_RADIUS_M = 0.15  # footprint disc used for collisions (a Nao is ~0.3 m across)
ROBOT_HEIGHT_M = 0.58


@dataclass(frozen=True)
class FieldBox:
    """An axis-aligned solid on the field (goal part, wall or obstacle): centre, half sizes."""

    cx: float
    cy: float
    hx: float
    hy: float
    height: float
    kind: str


def static_boxes(border_walls: bool) -> list[FieldBox]:
    """Goal posts, goal frames and (``border_walls``) the carpet walls."""
    boxes: list[FieldBox] = []
    post_cy = GOAL_WIDTH_M / 2 + GOAL_POST_SIZE_M / 2
    h = GOAL_POST_SIZE_M / 2
    for gx in (OPPONENT_GOAL_X_M, OWN_GOAL_X_M):
        s = 1.0 if gx > 0 else -1.0
        for py in (post_cy, -post_cy):
            boxes.append(FieldBox(gx, py, h, h, GOAL_HEIGHT_M, "goal_post"))
        # The goal frame behind the line: back and two sides.
        back_x = gx + s * (GOAL_DEPTH_M + WALL_THICKNESS_M / 2)
        boxes.append(FieldBox(back_x, 0.0, WALL_THICKNESS_M / 2, post_cy + h, GOAL_HEIGHT_M, "goal_back"))
        side_len = GOAL_DEPTH_M - h
        side_cx = gx + s * (h + side_len / 2)
        for py in (post_cy + h / 2, -(post_cy + h / 2)):
            boxes.append(FieldBox(side_cx, py, side_len / 2, h / 2, GOAL_HEIGHT_M, "goal_side"))
    if border_walls:
        t = WALL_THICKNESS_M / 2
        lx, ly = CARPET_HALF_LENGTH_M + t, CARPET_HALF_WIDTH_M + t
        boxes += [
            FieldBox(lx, 0.0, t, ly + t, WALL_HEIGHT_M, "wall"),
            FieldBox(-lx, 0.0, t, ly + t, WALL_HEIGHT_M, "wall"),
            FieldBox(0.0, ly, lx + t, t, WALL_HEIGHT_M, "wall"),
            FieldBox(0.0, -ly, lx + t, t, WALL_HEIGHT_M, "wall"),
        ]
    return boxes


def obstacle_box(o: Obstacle) -> FieldBox:
    return FieldBox(o.x_m, o.y_m, o.size_x_m / 2, o.size_y_m / 2, OBSTACLE_HEIGHT_M, o.kind)


def box_array(boxes: Sequence[FieldBox]) -> np.ndarray:
    """(N, 4) [cx, cy, hx, hy] of ``boxes``, what :func:`clearance_m` and the ball read."""
    return np.array([[b.cx, b.cy, b.hx, b.hy] for b in boxes], dtype=float)


def clearance_m(boxes: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Per point, the distance to the nearest of ``boxes`` (:func:`box_array`; 0 inside one)."""
    xs, ys = np.atleast_1d(np.asarray(xs, dtype=float)), np.atleast_1d(np.asarray(ys, dtype=float))
    b = boxes
    qx = np.maximum(np.abs(xs[:, None] - b[None, :, 0]) - b[None, :, 2], 0.0)
    qy = np.maximum(np.abs(ys[:, None] - b[None, :, 1]) - b[None, :, 3], 0.0)
    return np.hypot(qx, qy).min(axis=1)


def place_random_obstacles(
    n: int,
    rng: np.random.Generator,
    *,
    robot_xy_m: tuple[float, float],
    ball_xy_m: tuple[float, float] | None,
    existing: Sequence[Obstacle] = (),
    robot_clearance_m: float = 0.6,
    ball_clearance_m: float = 0.5,
    min_separation_m: float = 0.5,
) -> tuple[Obstacle, ...]:
    """``n`` standing robots at random inside the field lines, not on the robot, the ball,
    each other or in either goal area. ValueError if they cannot be placed."""
    placed: list[Obstacle] = list(existing)
    new: list[Obstacle] = []
    margin = 0.3
    for _ in range(n):
        for _attempt in range(2000):
            x = float(rng.uniform(-FIELD_LENGTH_M / 2 + margin, FIELD_LENGTH_M / 2 - margin))
            y = float(rng.uniform(-FIELD_WIDTH_M / 2 + margin, FIELD_WIDTH_M / 2 - margin))
            if abs(x) > FIELD_LENGTH_M / 2 - GOAL_AREA_DEPTH_M - 0.2 and abs(y) < GOAL_AREA_HALF_WIDTH_M + 0.2:
                continue
            if math.hypot(x - robot_xy_m[0], y - robot_xy_m[1]) < robot_clearance_m:
                continue
            if ball_xy_m is not None and math.hypot(x - ball_xy_m[0], y - ball_xy_m[1]) < ball_clearance_m:
                continue
            if any(math.hypot(x - o.x_m, y - o.y_m) < min_separation_m for o in placed):
                continue
            o = Obstacle(x, y)
            placed.append(o)
            new.append(o)
            break
        else:
            raise ValueError(f"could not place {n} random obstacles without overlap")
    return tuple(new)


def distort_obstacles(
    obstacles: Sequence[Obstacle], rng: np.random.Generator, *, max_shift_m: float = 0.2
) -> tuple[Obstacle, ...]:
    """Each obstacle moved by U(-max_shift, max_shift) in x and y (7.3: "randomly distorted")."""
    out = []
    for o in obstacles:
        dx, dy = rng.uniform(-max_shift_m, max_shift_m, size=2)
        out.append(Obstacle(o.x_m + float(dx), o.y_m + float(dy), o.size_x_m, o.size_y_m, o.kind))
    return tuple(out)
