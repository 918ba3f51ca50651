"""One obstacle-avoidance trial (thesis 6.1, 7.1): from near the own goal to within 1 m of the
opponent goal, without touching anything, within a time limit.

Each decision is one segment: scan the field (the head pan, charged as ``scan_time_s``),
perceive, decide (fig. 3.4, or fig. 3.3 with a teacher in training), walk straight to the
destination, ending turned towards the opponent goal so that "forward" keeps meaning what
the low-resolution algorithm assumes. The trial succeeds as soon as the robot's true path
passes within 1 m of the goal centre (the task ends there, thesis 6.2).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from robot_side.link.field_geometry import GOAL_CENTRE_XY_M, GOAL_REACHED_M, OPPONENT_GOAL_X_M, Pose2D
from robot_side.link.task_wire import Perception
from robot_side.tasks.obstacle import resolutions as R
from robot_side.tasks.obstacle.arbitrator import ObstacleMRMC
from robot_side.common.validation import check_fields, ranged

OUTCOMES: tuple[str, ...] = ("reached", "collision", "timeout")
ACTION_KINDS: tuple[str, ...] = tuple(f"{lvl}_{src}" for lvl in R.RESOLUTION_NAMES for src in ("model", "correction"))


class Referee(Protocol):
    """What a trial reads of the world's truth to score itself, as a referee at the field
    would: where the robot really is and whether it touched anything (never the obstacles,
    never for a decision; a teacher sees the field for itself)."""

    @property
    def robot_pose(self) -> Pose2D: ...

    @property
    def collided(self) -> bool: ...


class ObstacleWorld(Protocol):
    """What a trial needs of the world (sim_bridge.field.FieldWorld has it)."""

    @property
    def time_s(self) -> float: ...

    def perceive(self) -> Perception: ...

    def truth(self) -> Referee: ...

    def wait(self, dt_s: float) -> None: ...

    def walk_to(self, x_m: float, y_m: float, *, heading_rad: float | None = None,
                max_time_s: float | None = None) -> object: ...


@dataclass(frozen=True)
class TrialConfig:
    """Limits of one trial.

    Attributes:
        time_limit_s: simulated time allowed (scans included).
        max_decisions: decisions allowed (a robot that stands still also fails).
        scan_time_s: the head scan before each decision (thesis 6.2: scans cost time).
    """

    time_limit_s: float = ranged(200.0, 0.0, None, "simulated s", low_open=True)
    max_decisions: int = ranged(40, 1, None, "decisions")
    scan_time_s: float = ranged(2.0, 0.0, None, "simulated s")

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass
class TrialResult:
    outcome: str
    time_s: float
    decisions: int
    actions: Counter = field(default_factory=Counter)
    path_xy_m: list[tuple[float, float]] = field(default_factory=list)
    destinations_xy_m: list[tuple[float, float]] = field(default_factory=list)
    finest_states: list[np.ndarray] = field(default_factory=list)
    decide_us: list[float] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.outcome == "reached"


def _segment_reaches_goal(x0: float, y0: float, x1: float, y1: float) -> bool:
    gx, gy = GOAL_CENTRE_XY_M
    dx, dy = x1 - x0, y1 - y0
    L2 = dx * dx + dy * dy
    t = 0.0 if L2 == 0 else min(1.0, max(0.0, ((gx - x0) * dx + (gy - y0) * dy) / L2))
    return math.hypot(x0 + t * dx - gx, y0 + t * dy - gy) < GOAL_REACHED_M


def goal_heading_rad(x_m: float, y_m: float) -> float:
    return math.atan2(0.0 - y_m, OPPONENT_GOAL_X_M - x_m)


def run_trial(world: ObstacleWorld, controller: ObstacleMRMC, *, config: TrialConfig = TrialConfig(),
              teacher=None, session: str = "") -> TrialResult:
    """Run one trial; with ``teacher`` it is a training session (fig. 3.3), else fig. 3.4."""
    t0 = world.time_s
    pose = world.truth().robot_pose
    res = TrialResult(outcome="timeout", time_s=0.0, decisions=0, path_xy_m=[(pose.x_m, pose.y_m)])
    while True:
        truth = world.truth()
        pose = truth.robot_pose
        if len(res.path_xy_m) >= 2 and _segment_reaches_goal(*res.path_xy_m[-2], *res.path_xy_m[-1]):
            res.outcome = "reached"
            break
        if truth.collided:
            res.outcome = "collision"
            break
        left_s = config.time_limit_s - (world.time_s - t0)
        if left_s <= 0 or res.decisions >= config.max_decisions:
            break
        world.wait(config.scan_time_s)
        perception = world.perceive()
        finest = R.finest_state(perception)
        tick0 = time.perf_counter_ns()
        if teacher is not None:
            # The teacher sees the field for itself; the robot shows it what it perceives.
            teacher.observe(perception)
            decision = controller.train_decision(finest, teacher, session=session, t_ns=time.monotonic_ns(),
                                                 tick=res.decisions)
        else:
            decision = controller.decide(finest)
        res.decide_us.append((time.perf_counter_ns() - tick0) / 1000.0)
        res.decisions += 1
        res.finest_states.append(finest)
        res.actions[f"{R.RESOLUTION_NAMES[decision.resolution]}_{decision.source}"] += 1
        x, y = R.destination(perception.believed_pose, decision.action)
        res.destinations_xy_m.append((x, y))
        left_s = config.time_limit_s - (world.time_s - t0)
        if left_s <= 0:
            break
        world.walk_to(x, y, heading_rad=goal_heading_rad(x, y), max_time_s=left_s)
        after = world.truth().robot_pose
        res.path_xy_m.append((after.x_m, after.y_m))
    res.time_s = world.time_s - t0
    return res


def start_pose(rng: np.random.Generator) -> Pose2D:
    """Near the own goal, facing the opponent goal (thesis 6.1: "starts in its own goal area")."""
    return Pose2D(-2.5 + float(rng.uniform(-0.1, 0.1)), float(rng.uniform(-0.3, 0.3)), 0.0)
