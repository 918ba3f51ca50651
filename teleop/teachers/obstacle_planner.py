"""The scripted obstacle teacher's path planner (privileged): the true cost-to-go to the goal area.

A grid Dijkstra from the target area (within ``GOAL_REACHED_M`` of the opponent goal's centre,
thesis 6.1) around the true obstacles and the goal posts, inflated by the robot's radius plus
a safety margin; straight-walk clearance tests on the same obstacles.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

import numpy as np

from robot_side.link.field_geometry import GOAL_CENTRE_XY_M, GOAL_REACHED_M, Obstacle

# Where the teacher lets the robot go: inside the carpet with room to spare, short of the
# goal frame (the target area lies in front of it anyway).
_X_RANGE_M = (-3.4, 2.9)
_Y_RANGE_M = (-2.4, 2.4)
# Goal posts of the opponent goal as obstacles (0.1 m squares at the post positions).
_POSTS = (Obstacle(3.0, 0.75, 0.1, 0.1, "goal_post"), Obstacle(3.0, -0.75, 0.1, 0.1, "goal_post"))


class FieldPlanner:
    """Cost-to-go to the goal area on a grid around inflated obstacles (privileged)."""

    def __init__(self, obstacles: Sequence[Obstacle], *, inflate_m: float, cell_m: float) -> None:
        self.obstacles = tuple(obstacles) + _POSTS
        self.inflate_m = inflate_m
        self.cell_m = cell_m
        self._ob = np.array([[o.x_m, o.y_m, o.size_x_m / 2, o.size_y_m / 2] for o in self.obstacles])
        self.xs = np.arange(_X_RANGE_M[0], _X_RANGE_M[1] + 1e-9, cell_m)
        self.ys = np.arange(_Y_RANGE_M[0], _Y_RANGE_M[1] + 1e-9, cell_m)
        gx, gy = np.meshgrid(self.xs, self.ys, indexing="ij")
        free = self.clearance(gx.ravel(), gy.ravel()).reshape(gx.shape) >= inflate_m
        goal = np.hypot(gx - GOAL_CENTRE_XY_M[0], gy - GOAL_CENTRE_XY_M[1]) < GOAL_REACHED_M - cell_m
        self.cost = self._dijkstra(free, goal & free)

    def clearance(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Distance from each point to the nearest obstacle box (inf without obstacles)."""
        xs, ys = np.asarray(xs, dtype=float), np.asarray(ys, dtype=float)
        qx = np.maximum(np.abs(xs[:, None] - self._ob[None, :, 0]) - self._ob[None, :, 2], 0.0)
        qy = np.maximum(np.abs(ys[:, None] - self._ob[None, :, 1]) - self._ob[None, :, 3], 0.0)
        return np.hypot(qx, qy).min(axis=1)

    def _dijkstra(self, free: np.ndarray, goal: np.ndarray) -> np.ndarray:
        nx, ny = free.shape
        cost = np.full(free.shape, np.inf)
        heap: list[tuple[float, int, int]] = []
        for i, j in zip(*np.nonzero(goal)):
            cost[i, j] = 0.0
            heap.append((0.0, int(i), int(j)))
        heapq.heapify(heap)
        steps = [(di, dj, self.cell_m * math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]
        while heap:
            c, i, j = heapq.heappop(heap)
            if c > cost[i, j]:
                continue
            for di, dj, w in steps:
                a, b = i + di, j + dj
                if 0 <= a < nx and 0 <= b < ny and free[a, b] and c + w < cost[a, b]:
                    cost[a, b] = c + w
                    heapq.heappush(heap, (c + w, a, b))
        return cost

    def cost_at(self, x_m: float, y_m: float) -> float:
        i = int(round((x_m - self.xs[0]) / self.cell_m))
        j = int(round((y_m - self.ys[0]) / self.cell_m))
        if not (0 <= i < len(self.xs) and 0 <= j < len(self.ys)):
            return math.inf
        return float(self.cost[i, j])

    def segment_clear(self, x0: float, y0: float, x1: float, y1: float, *, radius_m: float) -> bool:
        """The straight walk (x0, y0) -> (x1, y1) keeps ``radius_m`` from every obstacle and
        stays in the teacher's region."""
        n = max(2, int(math.ceil(math.hypot(x1 - x0, y1 - y0) / 0.03)) + 1)
        t = np.linspace(0.0, 1.0, n)[1:]
        xs, ys = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
        inside = ((xs >= _X_RANGE_M[0]) & (xs <= _X_RANGE_M[1]) & (ys >= _Y_RANGE_M[0]) & (ys <= _Y_RANGE_M[1]))
        return bool(inside.all() and (self.clearance(xs, ys) >= radius_m).all())


def into_target_area(x0: float, y0: float, x1: float, y1: float) -> tuple[float, float]:
    """(x1, y1), or the first point of the straight walk (x0, y0) -> (x1, y1) within
    ``GOAL_REACHED_M`` of the goal centre if it gets there (and does not start there)."""
    gx, gy = GOAL_CENTRE_XY_M
    dx, dy, fx, fy = x1 - x0, y1 - y0, x0 - gx, y0 - gy
    a, b, c = dx * dx + dy * dy, 2.0 * (fx * dx + fy * dy), fx * fx + fy * fy - GOAL_REACHED_M ** 2
    disc = b * b - 4.0 * a * c
    if a == 0.0 or c <= 0.0 or disc < 0.0:
        return x1, y1
    t = (-b - math.sqrt(disc)) / (2.0 * a)
    if not 0.0 <= t <= 1.0:
        return x1, y1
    # Just inside, so that goal_reached holds at the end point.
    t = min(1.0, t + 1e-6 / math.sqrt(a))
    return x0 + t * dx, y0 + t * dy
