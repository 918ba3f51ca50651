"""A scripted dribbling teacher that plays the human of thesis 5.6.1 with privileged knowledge.

It watches the field as a person standing there does (:attr:`ScriptedDribbleTeacher.watch`:
the field's ground truth, :class:`~robot_side.link.field_geometry.FieldTruth`, the true
obstacles, ball and robot pose, which the robot never sees) and judges each decision:

- Shoot is right when the straight line from the ball to the goal centre passes every true
  obstacle with ``shot_clearance_m`` to spare and the goal is within ``shot_range_m``.
- Otherwise the teacher wants a Dribble and rates each of the 15 dribble directions by where
  a ``dribble_m`` kick would leave the ball: on the field, clear of obstacles, and best where a
  direct shot is open from there, then nearer the goal. Of equally good directions it prefers
  the left one (the thesis's teacher advised "dribble left" in its symmetric Case 3).

A wrong first-level action is corrected (a Dribble correction leaves the direction to the
model when the model's direction is acceptable, else names the best one); a wrong direction
of a right Dribble is corrected at the second level.

The teacher is fallible: of the decisions it should correct, a fraction ``mistake_rate``
goes wrong (half of them it misses, half it corrects to a random wrong action or
direction); of the decisions it should leave alone, a fraction ``spurious_rate`` (default
``mistake_rate / 5``: a watching human rarely presses a button for a decision that looks
right) gets a spurious random correction. Every wrong correction is stored like a right one.

Like the walk teacher it is the teacher's side of the link: it imports only
``robot_side.link`` and ``robot_side.common``; whoever runs the session (an experiment)
gives it its eyes on the field (``watch``), the robot's behaviour asks it for its word
(``review``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from robot_side.common.validation import check_fields, ranged
from robot_side.link.field_geometry import (
    FIELD_LENGTH_M,
    FIELD_WIDTH_M,
    N_SLOTS,
    OPPONENT_GOAL_X_M,
    SLOT_CENTRES_RAD,
    FieldTruth,
    Obstacle,
)
from robot_side.link.task_wire import ACTION_DRIBBLE as DRIBBLE
from robot_side.link.task_wire import ACTION_LEVEL, DIRECTION_LEVEL, DribbleFeedback
from robot_side.link.task_wire import ACTION_SHOOT as SHOOT


class Decision(Protocol):
    """What the teacher reads of a dribbling decision (robot_side.tasks.dribble.reuse's DribbleDecision)."""

    @property
    def action(self) -> int: ...

    @property
    def direction(self) -> int | None: ...

    @property
    def model_direction(self) -> int: ...


@dataclass(frozen=True)
class TeacherConfig:
    """How the scripted teacher judges.

    Attributes:
        mistake_rate: of the decisions that need a correction, the fraction the teacher
            gets wrong (missed or wrongly corrected, half each), 0..1.
        spurious_rate: of the decisions that need none, the fraction it corrects anyway
            (random); None: ``mistake_rate / 5``.
        shot_clearance_m: free margin the ball's straight path to the goal needs around
            every obstacle (ball radius plus the shot's spread near the obstacles).
        shot_range_m: the farthest goal distance the teacher still shoots from (the field's
            strong shoot rolls 4.0 m +- 15 % +- the motion noise, so 3.5 m reaches the goal nearly always).
        dribble_m: the dribble kick's nominal distance (the thesis's fixed 100 cm).
        dribble_clearance_m: free margin a dribble's path needs around obstacles.
        field_margin_m: how far inside the field lines a dribble must end.
        accept_m: a direction whose rating is within this of the best one is acceptable.
        tie_m: directions rated within this of the best are "equally good"; of those the
            teacher names the leftmost (a consistent bias, so its corrections agree).
    """

    mistake_rate: float = ranged(0.0, 0.0, 1.0, "fraction")
    spurious_rate: float | None = ranged(None, 0.0, 1.0, "fraction, or none: mistake_rate / 5", optional=True)
    shot_clearance_m: float = 0.15
    shot_range_m: float = 3.5
    dribble_m: float = 1.0
    dribble_clearance_m: float = 0.2
    field_margin_m: float = 0.3
    accept_m: float = 0.4
    tie_m: float = 0.25

    def __post_init__(self) -> None:
        check_fields(self)

    @property
    def effective_spurious_rate(self) -> float:
        return self.mistake_rate / 5 if self.spurious_rate is None else self.spurious_rate


def _segment_rect_distance(p0: np.ndarray, p1: np.ndarray, ob: Obstacle) -> float:
    """Shortest distance from segment p0-p1 to the obstacle's axis-aligned footprint."""
    hx, hy = ob.size_x_m / 2, ob.size_y_m / 2
    c = np.array([ob.x_m, ob.y_m])
    # Sample the segment densely: exact enough at centimetre scale and simple to trust.
    n = max(2, int(np.linalg.norm(p1 - p0) / 0.02) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = p0 + t * (p1 - p0) - c
    dx = np.maximum(np.abs(pts[:, 0]) - hx, 0.0)
    dy = np.maximum(np.abs(pts[:, 1]) - hy, 0.0)
    return float(np.min(np.hypot(dx, dy)))


class ScriptedDribbleTeacher:
    """The teacher: ``review(decision)`` -> a :class:`~robot_side.link.task_wire.DribbleFeedback`
    or None (no correction), judged on what ``watch()`` shows of the field now.

    Args:
        config: how it judges.
        seed: its random stream (mistakes, spurious corrections).
        watch: what a person at the field sees now (e.g. a simulated world's ``truth``); whoever
            runs the session sets it per episode.
    """

    def __init__(self, config: TeacherConfig | None = None, *, seed: int = 0,
                 watch: Callable[[], FieldTruth] | None = None) -> None:
        self.config = config or TeacherConfig()
        self.rng = np.random.default_rng(seed)
        self.goal = np.array([OPPONENT_GOAL_X_M, 0.0])
        self.watch = watch

    # -- judgement on ground truth ------------------------------------------------------

    def path_clear(self, p0: np.ndarray, p1: np.ndarray, obstacles: tuple[Obstacle, ...], clearance_m: float) -> bool:
        return all(_segment_rect_distance(p0, p1, ob) >= clearance_m for ob in obstacles)

    def shot_open(self, ball_xy: np.ndarray, obstacles: tuple[Obstacle, ...]) -> bool:
        b = np.asarray(ball_xy, dtype=float)
        if np.linalg.norm(self.goal - b) > self.config.shot_range_m:
            return False
        return self.path_clear(b, self.goal, obstacles, self.config.shot_clearance_m)

    def direction_ratings(self, truth: FieldTruth) -> np.ndarray:
        """(15,) rating per dribble direction, lower is better (inf: not allowed)."""
        cfg = self.config
        b = np.asarray(truth.ball_xy_m, dtype=float)
        th = truth.robot_pose.theta_rad
        out = np.full(N_SLOTS, np.inf)
        half_l, half_w = FIELD_LENGTH_M / 2 - cfg.field_margin_m, FIELD_WIDTH_M / 2 - cfg.field_margin_m
        for j in range(N_SLOTS):
            a = th + SLOT_CENTRES_RAD[j]
            land = b + cfg.dribble_m * np.array([math.cos(a), math.sin(a)])
            if abs(land[0]) > half_l or abs(land[1]) > half_w:
                continue
            if not self.path_clear(b, land, truth.obstacles, cfg.dribble_clearance_m):
                continue
            to_goal = float(np.linalg.norm(self.goal - land))
            # An open shot from the landing point beats any amount of progress without one.
            out[j] = to_goal + (0.0 if self.shot_open(land, truth.obstacles) else 10.0)
        return out

    def best_direction(self, ratings: np.ndarray) -> int:
        if not np.any(np.isfinite(ratings)):
            return N_SLOTS // 2
        best = float(np.min(ratings))
        # Of (nearly) equally good directions the leftmost: the thesis teacher's "dribble left".
        near = np.flatnonzero(ratings <= best + self.config.tie_m)
        return int(near.max())

    def wanted(self, truth: FieldTruth) -> tuple[int, np.ndarray]:
        """(the action the teacher wants, the direction ratings)."""
        b = np.asarray(truth.ball_xy_m, dtype=float)
        ratings = self.direction_ratings(truth)
        return (SHOOT if self.shot_open(b, truth.obstacles) else DRIBBLE), ratings

    def acceptable(self, ratings: np.ndarray, direction: int) -> bool:
        best = float(np.min(ratings))
        return bool(np.isfinite(ratings[direction]) and ratings[direction] <= best + self.config.accept_m) \
            or not np.isfinite(best)

    # -- the correction -----------------------------------------------------------------

    def review(self, decision: Decision) -> DribbleFeedback | None:
        """The teacher's correction of ``decision`` on the field as it sees it now (None: no
        correction)."""
        if self.watch is None:
            raise RuntimeError("the teacher has no view of the field: set watch before review()")
        return self.correction(self.watch(), decision)

    def correction(self, truth: FieldTruth, decision: Decision) -> DribbleFeedback | None:
        """The teacher's correction of ``decision`` on ``truth`` (None: no correction)."""
        wanted, ratings = self.wanted(truth)
        right = self._right_feedback(wanted, ratings, decision)
        if right is not None:
            if self.config.mistake_rate > 0 and self.rng.random() < self.config.mistake_rate:
                return None if self.rng.random() < 0.5 else self._random_feedback(decision)
            return right
        spurious = self.config.effective_spurious_rate
        if spurious > 0 and self.rng.random() < spurious:
            return self._random_feedback(decision)
        return None

    def _right_feedback(self, wanted: int, ratings: np.ndarray, d: Decision) -> DribbleFeedback | None:
        if d.action != wanted:
            if wanted == SHOOT:
                return DribbleFeedback(ACTION_LEVEL, SHOOT)
            if self.acceptable(ratings, d.model_direction):
                return DribbleFeedback(ACTION_LEVEL, DRIBBLE, None)
            return DribbleFeedback(ACTION_LEVEL, DRIBBLE, self.best_direction(ratings))
        if d.action == DRIBBLE and d.direction is not None and not self.acceptable(ratings, d.direction):
            return DribbleFeedback(DIRECTION_LEVEL, DRIBBLE, self.best_direction(ratings))
        return None

    def _random_feedback(self, d: Decision) -> DribbleFeedback:
        if d.action == DRIBBLE and self.rng.random() < 0.5:
            others = [j for j in range(N_SLOTS) if j != d.direction]
            return DribbleFeedback(DIRECTION_LEVEL, DRIBBLE, int(self.rng.choice(others)), mistake=True)
        if d.action == SHOOT:
            return DribbleFeedback(ACTION_LEVEL, DRIBBLE, int(self.rng.integers(N_SLOTS)), mistake=True)
        return DribbleFeedback(ACTION_LEVEL, SHOOT, mistake=True)
