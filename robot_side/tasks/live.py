"""The live path of the task domains: every decision goes to the teacher console over Zenoh
(thesis 6.1.4, fig. 6.7), and in training the console's human is the teacher.

- :class:`ConsoleTeacher` is an obstacle-avoidance ``Teacher``
  (``robot_side.tasks.obstacle.arbitrator.Teacher``): at each level fig. 3.3 reviews, it
  publishes the decision (perception, believed pose, resolution, chosen action, destination)
  through a :class:`~robot_side.tasks.console_link.TaskRobotLink` and waits up to ``wait_s`` for
  the teacher's command for that decision. An accepted CORRECT becomes a correct
  ``ObstacleFeedback`` at that level, an accepted ELABORATE an elaborate one; no command in time
  lets the robot's action stand. ``ObstacleMRMC.train_decision`` then stores the
  demonstration and goes finer exactly as with the scripted teacher.
- :class:`ConsoleDribbleTeacher` is the same for dribbling (a Shoot/Dribble correction is a
  first-level correction, a Dribble with a direction carries it).
- :class:`PublishingController` / :class:`PublishingDecider` wrap an execution-mode
  controller (fig. 3.4) / dribbling decider: each decision is published, nothing waits;
  commands that arrive are drained and counted as refused (``autonomous``).

Where demonstrations are stored: exactly once, by the task's own training code, in the
databases the experiments and autonomous mode read (``ObstacleDatabases`` /
``DribbleCorrections``). The link therefore runs with ``databases=None``: it checks each
command against the decision it names (stale, resolution, action) and stores nothing.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robot_side.link import task_wire as tw
from robot_side.link.field_geometry import SLOT_CENTRES_RAD
from robot_side.link.task_wire import CORRECT, ELABORATE, ObstacleFeedback, Perception
from robot_side.tasks.console_link import ReceivedCommand, TaskRobotLink
from robot_side.tasks.obstacle import resolutions as R

log = logging.getLogger(__name__)

# While the robot waits, it re-broadcasts its decision so a console that connects (or whose
# route is set up) later still sees it.
REPUBLISH_S = 0.25
AUTONOMOUS = "autonomous"  # refusal reason for commands that arrive outside training
NOT_FINER = "no_finer"     # an elaborate the controller cannot follow (single-resolution mode)


@dataclass
class LiveCounters:
    """What crossed the link in one session.

    Attributes:
        decisions: decisions made (one per ``observe`` / dribbling review).
        published: decision broadcasts (re-broadcasts while waiting included).
        commands_received: every command read off the link.
        commands_used: commands that became feedback.
        commands_refused: by reason (the link's, plus ``no_finer`` and ``autonomous``).
        feedback: used feedback by ``"<kind>_<level name>"``.
        timeouts: reviews where no command came within ``wait_s``.
    """

    decisions: int = 0
    published: int = 0
    commands_received: int = 0
    commands_used: int = 0
    commands_refused: Counter = field(default_factory=Counter)
    feedback: Counter = field(default_factory=Counter)
    timeouts: int = 0

    def take(self, got: list[ReceivedCommand]) -> None:
        self.commands_received += len(got)
        for rc in got:
            if not rc.accepted:
                self.commands_refused[rc.reason] += 1

    def as_dict(self) -> dict[str, Any]:
        return {"decisions": self.decisions, "published": self.published,
                "commands_received": self.commands_received, "commands_used": self.commands_used,
                "commands_refused": dict(self.commands_refused), "feedback": dict(self.feedback),
                "timeouts": self.timeouts}


@dataclass(frozen=True)
class ReviewRecord:
    """One review at one level: what was shown and what the teacher said (None: nothing)."""

    decision_seq: int
    level: int
    shown_action: np.ndarray
    feedback: Any | None
    perception: Perception


def _wait_accepted(link: TaskRobotLink, decision: tw.DecisionState, wait_s: float, counters: LiveCounters,
                   accept: Any) -> ReceivedCommand | None:
    """Publish ``decision`` and wait (monotonic deadline) for the first accepted command that
    ``accept(rc)`` takes; refused ones are counted and the wait goes on."""
    link.publish(decision)
    counters.published += 1
    now = time.monotonic()
    deadline = now + wait_s
    next_pub = now + REPUBLISH_S
    while True:
        now = time.monotonic()
        if now >= deadline:
            return None
        got = link.wait_for_command(min(deadline, next_pub) - now)
        counters.take(got)
        for rc in got:
            if not rc.accepted:
                continue
            reason = accept(rc)
            if reason is None:
                counters.commands_used += 1
                return rc
            counters.commands_refused[reason] += 1
            log.info("teacher command not used (%s)", reason)
        if time.monotonic() >= next_pub:
            link.publish(decision)
            counters.published += 1
            next_pub = time.monotonic() + REPUBLISH_S


def _obstacle_decision(seq: int, level: int, perception: Perception, level_state: np.ndarray,
                       level_action: np.ndarray, *, source: str, episode: int,
                       similarity: float | None = None) -> tw.DecisionState:
    """The broadcast of one obstacle decision at ``level`` (console-api.md layout)."""
    pose = perception.believed_pose
    finest_action = R.f_action(level)(np.asarray(level_action, dtype=float))
    x, y = R.destination(pose, finest_action)
    if level == R.HIGH:
        code, shown = tw.ACTION_POINT, np.zeros(0)
    else:
        code, shown = round(float(level_action[0])), np.asarray(level_state, dtype=float)
    return tw.DecisionState(task=tw.TASK_OBSTACLE, decision_seq=seq, resolution=level, perception=perception,
                            level_state=shown, action_code=code, destination_xy_m=(float(x), float(y)),
                            direction_rad=float(finest_action[0]), source=source, similarity=similarity,
                            episode=episode)


class ConsoleTeacher:
    """The human at the console as fig. 3.3's teacher (obstacle avoidance).

    Args:
        link: the robot's end of the console (opened with ``databases=None``: the controller's
            ``train_decision`` stores every demonstration, once).
        wait_s: how long each review waits for the teacher's command.
        episode: the trial number shown (the console's path trail restarts with a new one);
            :meth:`new_episode` advances it.
    """

    def __init__(self, link: TaskRobotLink, *, wait_s: float, episode: int = 1) -> None:
        if link.task != tw.TASK_OBSTACLE:
            raise ValueError(f"ConsoleTeacher needs an obstacle link, not {link.task!r}")
        if not wait_s >= 0:
            raise ValueError(f"wait_s {wait_s}: must be >= 0")
        self.link = link
        self.wait_s = float(wait_s)
        self.episode = int(episode)
        self.decision_seq = 0
        self.counters = LiveCounters()
        self.history: list[ReviewRecord] = []
        self._perception: Perception | None = None

    def new_episode(self) -> None:
        self.episode += 1

    def observe(self, perception: Perception) -> None:
        """A new decision (``behaviour.run_trial`` calls this before each one); the console
        shows the robot's believed pose and perception (what the human sees of the field
        beyond that, it sees for itself)."""
        self._perception = perception
        self.decision_seq += 1
        self.counters.decisions += 1

    def review(self, level: int, level_state: np.ndarray, level_action: np.ndarray,
               finest_action: np.ndarray, *, can_elaborate: bool, reused: bool = False) -> ObstacleFeedback | None:
        if self._perception is None:
            raise RuntimeError("review before observe: the teacher has not seen the decision")
        perception = self._perception
        d = _obstacle_decision(self.decision_seq, level, perception, level_state, level_action,
                               source="correction" if reused else "model", episode=self.episode)

        def accept(rc: ReceivedCommand) -> str | None:
            if rc.kind == ELABORATE and not can_elaborate:
                return NOT_FINER
            return None

        rc = _wait_accepted(self.link, d, self.wait_s, self.counters, accept)
        fb: ObstacleFeedback | None = None
        if rc is None:
            self.counters.timeouts += 1
        elif rc.kind == ELABORATE:
            fb = ObstacleFeedback(ELABORATE)
        else:
            # The link's action is the level's: [slot] at low/medium, (angle_rad, distance_cm)
            # relative to the believed pose at high (from the clicked field point).
            fb = ObstacleFeedback(CORRECT, np.asarray(rc.action, dtype=float).copy())
            # Show what the robot now does (source "teacher", the corrected destination).
            shown = _obstacle_decision(self.decision_seq, level, perception, level_state, fb.action,
                                       source="teacher", episode=self.episode)
            self.link.publish(shown)
            self.counters.published += 1
        if fb is not None:
            self.counters.feedback[f"{fb.kind}_{R.RESOLUTION_NAMES[level]}"] += 1
        self.history.append(ReviewRecord(self.decision_seq, level, np.asarray(level_action, dtype=float).copy(),
                                         fb, perception))
        return fb


class _Publishing:
    """What both publishing wrappers share: the link, the world, decision and episode counts."""

    def __init__(self, inner: Any, link: TaskRobotLink, world: Any, *, episode: int = 1) -> None:
        self.inner = inner
        self.link = link
        self.world = world
        self.episode = int(episode)
        self.decision_seq = 0
        self.counters = LiveCounters()

    def new_episode(self) -> None:
        self.episode += 1


class PublishingController(_Publishing):
    """An execution-mode controller (fig. 3.4) whose every decision is broadcast; no waiting.

    Args:
        controller: an ``ObstacleMRMC`` (anything with ``decide(finest) -> Decision``).
        link: the robot's end of the console.
        world: the field world; its ``last_perception`` is the perception the decision used
            (``behaviour.run_trial`` perceives once per decision).
    """

    @property
    def controller(self) -> Any:
        return self.inner

    def decide(self, finest: np.ndarray) -> Any:
        decision = self.controller.decide(finest)
        perception = self.world.last_perception
        self.decision_seq += 1
        self.counters.decisions += 1
        level = int(decision.resolution)
        level_action = _level_action(level, np.asarray(decision.action, dtype=float))
        level_state = R.f_state(level)(finest) if level != R.HIGH else np.zeros(0)
        d = _obstacle_decision(self.decision_seq, level, perception, level_state, level_action,
                               source=decision.source, episode=self.episode, similarity=decision.similarity)
        self.link.publish(d)
        self.counters.published += 1
        _drain_autonomous(self.link, self.counters)
        return decision


def _level_action(level: int, finest_action: np.ndarray) -> np.ndarray:
    """The level's action back from a Decision's (angle_rad, distance_cm)."""
    if level == R.HIGH:
        return finest_action
    return np.array([float(R.slot_action(level, float(finest_action[0])))])


def _drain_autonomous(link: TaskRobotLink, counters: LiveCounters) -> None:
    got = link.poll()
    counters.take(got)
    for rc in got:
        if rc.accepted:
            counters.commands_refused[AUTONOMOUS] += 1


# -- dribbling ------------------------------------------------------------------------------
_DECISION_SKILL = tw.SKILLS.index("align")  # decided at the ball; aligning comes next (fig. 5.3)


def _dribble_decision(seq: int, perception: Perception, action: int, direction: int | None, *, source: str,
                      episode: int, similarity: float | None = None) -> tw.DecisionState:
    return tw.DecisionState(
        task=tw.TASK_DRIBBLE, decision_seq=seq, resolution=0, perception=perception, action_code=int(action),
        direction_rad=None if direction is None else float(SLOT_CENTRES_RAD[int(direction)]),
        destination_xy_m=None, source=source, similarity=similarity, skill=_DECISION_SKILL, episode=episode)


class ConsoleDribbleTeacher:
    """The human at the console as the dribbling teacher (``behaviour.run_episode``'s
    ``teacher``): Shoot / Dribble (+ direction) is a first-level correction
    (``task_wire.DribbleFeedback(level=ACTION_LEVEL, ...)``); ``run_episode`` stores it once
    in the correction database through ``apply_feedback``.

    Args:
        link: the robot's end of the console (``databases=None``).
        world: the field world (its ``last_perception`` is the decision's perception).
        wait_s: how long each decision waits for the teacher.
    """

    def __init__(self, link: TaskRobotLink, world: Any, *, wait_s: float, episode: int = 1) -> None:
        if link.task != tw.TASK_DRIBBLE:
            raise ValueError(f"ConsoleDribbleTeacher needs a dribble link, not {link.task!r}")
        self.link = link
        self.world = world
        self.wait_s = float(wait_s)
        self.episode = int(episode)
        self.decision_seq = 0
        self.counters = LiveCounters()
        self.history: list[ReviewRecord] = []

    def new_episode(self) -> None:
        self.episode += 1

    def review(self, decision: Any) -> tw.DribbleFeedback | None:
        perception = self.world.last_perception
        self.decision_seq += 1
        self.counters.decisions += 1
        src = decision.action_source
        d = _dribble_decision(self.decision_seq, perception, decision.action, decision.direction,
                              source=src, episode=self.episode, similarity=decision.action_similarity)
        rc = _wait_accepted(self.link, d, self.wait_s, self.counters, lambda rc: None)
        fb = None
        if rc is None:
            self.counters.timeouts += 1
        else:
            code, slot = int(rc.action[0]), int(rc.action[1])
            direction = None if slot < 0 or code != tw.ACTION_DRIBBLE else slot
            fb = tw.DribbleFeedback(level=tw.ACTION_LEVEL, action=code, direction=direction)
            self.counters.feedback[f"{CORRECT}_action"] += 1
            self.link.publish(_dribble_decision(self.decision_seq, perception, code, direction, source="teacher",
                                                episode=self.episode))
            self.counters.published += 1
        self.history.append(ReviewRecord(self.decision_seq, 0, np.array([float(decision.action)]), fb, perception))
        return fb


class PublishingDecider(_Publishing):
    """A dribbling decider (``DribbleMC``) whose every decision is broadcast; no waiting."""

    @property
    def decider(self) -> Any:
        return self.inner

    def decide(self, state: Any, *, tick: int = 0) -> Any:
        decision = self.decider.decide(state, tick=tick)
        self.decision_seq += 1
        self.counters.decisions += 1
        self.link.publish(_dribble_decision(self.decision_seq, self.world.last_perception, decision.action,
                                            decision.direction, source=decision.action_source,
                                            episode=self.episode, similarity=decision.action_similarity))
        self.counters.published += 1
        _drain_autonomous(self.link, self.counters)
        return decision


# -- the field in Rerun ---------------------------------------------------------------------
def _action_text(d: tw.DecisionState) -> str:
    """A decision's chosen action in words (the console's vocabulary)."""
    if d.task == tw.TASK_DRIBBLE:
        kick = "shoot" if d.action_code == tw.ACTION_SHOOT else "dribble"
        return kick if d.direction_rad is None else f"{kick} towards {np.degrees(d.direction_rad):+.0f} deg"
    if d.action_code == tw.ACTION_POINT:
        return "walk to the point"
    return f"slot {d.action_code}" + ("" if d.direction_rad is None else f" ({np.degrees(d.direction_rad):+.0f} deg)")


class RecordingLink:
    """A :class:`TaskRobotLink` whose every published decision is also drawn on the field in
    Rerun (:class:`robot_side.tasks.field_log.FieldLog`), with the world's truth when
    ``world`` is set (the caller sets it per trial). Everything else is the link's."""

    def __init__(self, link: TaskRobotLink, field_log: Any, world: Any = None) -> None:
        self._link = link
        self.field_log = field_log
        self.world = world

    def __getattr__(self, name: str) -> Any:
        return getattr(self._link, name)

    def publish(self, decision: tw.DecisionState) -> Any:
        out = self._link.publish(decision)
        world = self.world
        self.field_log.log_decision(
            decision_seq=decision.decision_seq, perception=decision.perception,
            truth=world.truth() if world is not None else None, resolution=decision.resolution_name,
            action=_action_text(decision), source=decision.source, destination_xy_m=decision.destination_xy_m,
            direction_rad=decision.direction_rad, similarity=decision.similarity,
            time_s=getattr(world, "time_s", None) if world is not None else None)
        return out
