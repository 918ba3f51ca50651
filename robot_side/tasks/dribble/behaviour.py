"""The ball dribbling behaviour (thesis 5.4, fig. 5.3) on the ball-handling skills of any :class:`BallWorld`.

search -> approach -> (head scan) *select action* -> [*select dribble direction*] -> align ->
kick -> search ... The two decision states are this module's: they call the Model alone or
M+C (:class:`~robot_side.tasks.dribble.reuse.DribbleMC`). During a demonstration session a
teacher reviews every decision (thesis 5.6.1): its correction replaces the action to be
executed and is stored, stamped with the observed state, in the correction database at the
level it was given (correction reuse stays on while training, as in the thesis's real-world
sessions, so the teacher need not repeat itself).

An episode ends when the ball is in the opponent goal (scored), or with a failure:
``out`` (over a side line, or an end line after a dribble), ``missed`` (a shoot that
crossed the opponent end line outside the goal: right action, imperfect actuation),
``own_goal``, ``timeout`` (time budget spent, or the ball was not found again).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

from robot_side.link.field_geometry import FIELD_LENGTH_M, SLOT_CENTRES_RAD
from robot_side.link.task_wire import ACTION_LEVEL, DribbleFeedback
from robot_side.tasks.dribble.correction import DribbleCorrections
from robot_side.tasks.dribble.model import DRIBBLE, SHOOT
from robot_side.tasks.dribble.reuse import DribbleDecision, DribbleMC
from robot_side.tasks.dribble.skills import (
    BallHandlingFSM,
    BallWorld,
    shoot_bearing_rad,
)
from robot_side.tasks.dribble.state import DribbleState, from_perception

SCORED, OUT, MISSED, OWN_GOAL, TIMEOUT = "scored", "out", "missed", "own_goal", "timeout"
FAILURE_KINDS: tuple[str, ...] = (OUT, MISSED, OWN_GOAL, TIMEOUT)
# The 2010 Dribbling Challenge allowed three minutes; the thesis's slowest model run took
# 237 s, so the budget is longer than the challenge's.
DEFAULT_TIMEOUT_S = 300.0
# A kick that misses the ball means the robot never got there (e.g. it is pinned against an
# obstacle): it steps back this far and tries again; this many misses in a row end the trial.
BACK_OFF_M = 0.3
MAX_MISSED_KICKS = 5


class DribbleTeacher(Protocol):
    """Reviews one decision; None means no correction. The teacher sees the field itself (a
    scripted one is given its view by whoever runs the session): the robot hands it only
    the decision."""

    def review(self, decision: DribbleDecision) -> DribbleFeedback | None: ...


@dataclass(frozen=True)
class DecisionRecord:
    """One executed decision: what was decided, by whom, and what the teacher did."""

    time_s: float
    action: int
    direction: int | None
    action_source: str
    direction_source: str | None
    corrected_level: str | None
    ball_before_xy_m: tuple[float, float]
    ball_after_xy_m: tuple[float, float]


@dataclass
class EpisodeResult:
    """One trial.

    Attributes:
        outcome: ``scored`` or one of :data:`FAILURE_KINDS`.
        time_s: simulated time until the episode ended (time to score when scored).
        decisions: every executed decision, in order.
        corrections: how many teacher corrections were given (training only).
        collisions: the robot touched an obstacle, goal part or wall at least once.
        wall_s: wall-clock time the episode took.
    """

    outcome: str
    time_s: float
    decisions: list[DecisionRecord] = field(default_factory=list)
    corrections: int = 0
    collisions: bool = False
    wall_s: float = 0.0

    @property
    def scored(self) -> bool:
        return self.outcome == SCORED

    def ball_path(self) -> list[tuple[float, float]]:
        if not self.decisions:
            return []
        return [self.decisions[0].ball_before_xy_m] + [d.ball_after_xy_m for d in self.decisions]


def apply_feedback(decision: DribbleDecision, feedback: DribbleFeedback, state: DribbleState, decider: DribbleMC,
                   corrections: DribbleCorrections | None, *, tick: int, t_ns: int) -> DribbleDecision:
    """Replace the decision with the teacher's correction and store it (thesis 5.6.1).

    ``feedback`` has ``level`` (ACTION_LEVEL / DIRECTION_LEVEL), ``action`` and ``direction``
    (None with a Dribble at the action level: left to the direction selection).
    """
    if feedback.level == ACTION_LEVEL:
        if corrections is not None:
            corrections.record_action(state, feedback.action,
                                      feedback.direction if feedback.action == DRIBBLE else None, t_ns=t_ns, tick=tick)
        if feedback.action == SHOOT:
            return DribbleDecision(SHOOT, None, "correction", None, decision.model_action, decision.model_direction,
                                   decision.action_similarity, None)
        if feedback.direction is not None:
            return DribbleDecision(DRIBBLE, int(feedback.direction), "correction", "correction", decision.model_action,
                                   decision.model_direction, decision.action_similarity, None)
        # Dribble, direction left to the robot: its direction selection (M or M+C) decides.
        again = decider.decide(state, tick=tick)
        direction = again.direction if again.action == DRIBBLE and again.direction is not None else decision.model_direction
        return DribbleDecision(DRIBBLE, int(direction), "correction",
                               again.direction_source if again.action == DRIBBLE else "model",
                               decision.model_action, decision.model_direction, decision.action_similarity,
                               again.direction_similarity)
    if corrections is not None:
        if decision.direction_from_action_level:
            # The wrong direction came with a first-level Dribble correction, which the second
            # level can never override: the right one goes to the first level, where the most
            # similar of the two will win from now on.
            corrections.record_action(state, DRIBBLE, int(feedback.direction), t_ns=t_ns, tick=tick)
        else:
            corrections.record_direction(state, int(feedback.direction), t_ns=t_ns, tick=tick)
    return DribbleDecision(DRIBBLE, int(feedback.direction), decision.action_source, "correction",
                           decision.model_action, decision.model_direction, decision.action_similarity,
                           decision.direction_similarity)


def _failure_kind(kick_kind: str, ball_xy: tuple[float, float]) -> str:
    # The world stops an "out" ball where it crossed the line: an opponent end line after a
    # shoot is a missed goal, anything else is out.
    if kick_kind == "shoot" and ball_xy[0] >= FIELD_LENGTH_M / 2 - 1e-6:
        return MISSED
    return OUT


def run_episode(world: BallWorld, decider: DribbleMC, *, teacher: DribbleTeacher | None = None,
                corrections: DribbleCorrections | None = None, timeout_s: float = DEFAULT_TIMEOUT_S,
                max_search_s: float = 30.0) -> EpisodeResult:
    """Run the dribbling behaviour on ``world`` (robot and ball already placed) until it
    scores, fails or runs out of time."""
    wall0 = time.perf_counter()
    fsm = BallHandlingFSM(world, max_search_s=max_search_s)
    t0 = world.time_s
    result = EpisodeResult(outcome=TIMEOUT, time_s=0.0)
    tick = 0
    missed_kicks = 0
    while world.time_s - t0 < timeout_s:
        dp = fsm.to_decision()
        if dp is None:
            break
        state = from_perception(dp.perception)
        decision = decider.decide(state, tick=tick)
        corrected = None
        if teacher is not None:
            fb = teacher.review(decision)
            if fb is not None:
                decision = apply_feedback(decision, fb, state, decider, corrections, tick=tick,
                                          t_ns=int((world.time_s - t0) * 1e9))
                corrected = fb.level
                result.corrections += 1
        before = world.truth().ball_xy_m
        if decision.action == SHOOT:
            kind, bearing = "shoot", shoot_bearing_rad(dp.perception)
        else:
            kind, bearing = "dribble", float(SLOT_CENTRES_RAD[decision.direction])
        kick = fsm.execute(kind, bearing)
        truth = world.truth()
        result.decisions.append(DecisionRecord(world.time_s - t0, decision.action, decision.direction,
                                               decision.action_source, decision.direction_source, corrected,
                                               before, truth.ball_xy_m))
        tick += 1
        if not kick.touched:
            missed_kicks += 1
            if missed_kicks >= MAX_MISSED_KICKS:
                break
            world.move_relative(-BACK_OFF_M, 0.0, 0.0)
            continue
        missed_kicks = 0
        if kick.outcome == "scored" or truth.ball_in_opponent_goal:
            result.outcome = SCORED
            break
        if kick.outcome == "own_goal" or truth.ball_in_own_goal:
            result.outcome = OWN_GOAL
            break
        if kick.outcome == "out" or truth.ball_out:
            result.outcome = _failure_kind(kind, truth.ball_xy_m)
            break
    result.time_s = world.time_s - t0
    result.collisions = bool(world.truth().collided)
    result.wall_s = time.perf_counter() - wall0
    return result
