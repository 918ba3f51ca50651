"""A scripted obstacle-avoidance teacher's review policy: plays the human of thesis 6.1.4 / 7.1.

It has privileged knowledge (what the thesis's modified console shows the teacher: the true
obstacle positions and the robot's true pose), seen through :attr:`ScriptedObstacleTeacher.watch`
as a person at the field sees it, and a path planner on the field
(:mod:`~teleop.teachers.obstacle_planner`: the true cost-to-go around the inflated
obstacles). It values an action on the truth with
:func:`~teleop.teachers.obstacle_valuation.walk_value`: where the robot will really end,
whether the straight walk there is clear, and the drop in cost-to-go it makes (a walk that
touches an obstacle is worth ``-collision_cost_m``). This module decides what to say:

- An action *stands* (no feedback) when its walk is clear, makes at least
  ``accept_fraction`` of the best progress a walk of its length could make, and does not end
  within ``waypoint_clearance_m`` of an obstacle (the next decision starts there).
- Otherwise the teacher weighs a correction as it will be *reused*: in every situation
  similar enough for fig. 3.4 to substitute it (at low the same boolean state, at medium
  also states one slot apart, which the 0.9 threshold admits; at high states above the high
  threshold). It remembers every decision point at every resolution (a first watching-only
  pass starts that memory) and corrects with the action -- clear and making progress here --
  whose mean value over those situations (up to ``memory``, spread over all of them) and the
  current one is best, if it beats the model's action there by ``min_gain_m``; an end point
  near an obstacle counts ``waypoint_cost_m`` less. At low that is the best of the five
  36-degree slot directions, at medium of the nine; at high a point the robot can see is
  free (inside the perceived free space minus the reuse margin), valued as the high
  resolution's reuse executes it (clipped to each situation's free space).
- Where it may elaborate instead (MRM+C), a coarse correction must moreover be clear in all
  those situations, rest on at least ``min_situations`` of them, do about as well there as
  the high-resolution algorithm (within ``coarse_slack_m``) and, optionally, patch an error
  of the model that is *systematic* at this resolution (no worse than the model's action in
  at least ``coarse_agreement`` of them; off by default) -- see
  :meth:`ScriptedObstacleTeacher._coarse_fix`. It must also suit the situations on the
  *field* that look the same at this resolution, not only the remembered ones: the teacher
  knows the field (``field_view``, what the robot would see from any pose), finds the
  look-alike poses on a grid and values the correction there
  (:meth:`ScriptedObstacleTeacher.fits_lookalikes`). Else the reason is one this resolution
  cannot tell apart and the teacher elaborates. Without a finer resolution it then says
  nothing (single-resolution sessions never run the look-alike test).
- A reused correction that is not good here (a wrong button earlier, or one that does not
  suit every situation it is reused in) is weighed again on all of them and replaced by a
  better correction or by the model's own action (at execution a correction is found before
  any elaboration, fig. 3.4, so only a correction can replace it).

With probability ``mistake_rate`` per correction it presses a wrong (random) button of the
current resolution instead, as a human teacher sometimes does.

Like the walk teacher it is the teacher's side of the link: it imports only ``robot_side.link``
and ``robot_side.common``. Whoever runs the session hands it the robot's algorithms, which it
simulates (:class:`~teleop.teachers.obstacle_valuation.RobotAlgorithms`), and its view of the
field (``watch``, ``field_view``); the robot's trial loop hands it only its perception and the
decisions to review.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from robot_side.common.validation import check_fields, ranged
from robot_side.link.field_geometry import GOAL_CENTRE_XY_M, FieldTruth, Obstacle, Pose2D, goal_reached
from robot_side.link.task_wire import CORRECT, ELABORATE, HIGH, LOW, MEDIUM, RESOLUTION_SLOTS, Perception
from robot_side.link.task_wire import ObstacleFeedback as Feedback
from teleop.teachers.obstacle_planner import FieldPlanner
from teleop.teachers.obstacle_valuation import RobotAlgorithms, end_point, situation_values, walk_value


@dataclass(frozen=True)
class TeacherConfig:
    """The scripted teacher's judgement.

    Attributes:
        accept_fraction: an action stands if it makes at least this fraction of the best
            progress a walk of its length could make, and is clear.
        clearance_m: extra distance kept from obstacles beyond the robot's radius.
        robot_radius_m: the robot's footprint radius (FieldWorld's collision disc).
        cell_m: planner grid cell.
        mistake_rate: probability that an intervention presses a random button instead.
        collision_cost_m: what a walk that touches an obstacle is worth (negative progress).
        memory: how many earlier situations similar enough for the correction to be reused
            in (the same boolean state, or one slot apart at medium) it is weighed on,
            evenly spread over all remembered.
        min_gain_m: a correction's mean value over those situations must beat the model
            action's by this much (m of cost-to-go).
        high_memory: the same at high (states above the high correction threshold).
        high_candidates: how many of the best high-resolution points here are weighed on them.
        waypoint_clearance_m: an end point nearer an obstacle than this (from the robot's
            centre) is a poor waypoint when a correction is weighed...
        waypoint_cost_m: ...and costs this much progress.
        replace_gain_m: a reused correction is replaced only by an action that beats it by
            this much over its situations (a teacher does not flip a stored correction back
            and forth between two about equally good actions).
        min_situations: where it could elaborate instead, the teacher corrects a coarse
            state only after seeing the robot look like this at least this often.
        coarse_agreement: where it could elaborate instead, a coarse correction must be no
            worse than the model's action (within ``min_gain_m``) in at least this share
            of the situations it will be reused in (the model's error is systematic there).
            Off (0) by default: 0.9 with ``coarse_slack_m = 0`` made MRM+C beat MRTE in
            every training session (seeds 0-2) but left only 41-48 % of its actions at low
            resolution, where the default keeps 51-66 % (``mrmc experiment obstacle
            --trials 40 --seed S``).
        coarse_slack_m: ...and its mean value there may fall short of the high-resolution
            algorithm's by at most this much (0: elaborating would do no better).
        lookalike_step_m: grid spacing of the field poses on which, where it could
            elaborate instead, the teacher looks for situations that look like the current
            one at the coarse resolution (``fits_lookalikes``; needs a ``field_view``).
        lookalike_collision_slack: on those look-alikes a coarse correction may collide at
            most this much more often than the high-resolution algorithm (one in 20).
    """

    accept_fraction: float = ranged(0.6, 0.0, 1.0, "fraction", low_open=True)
    clearance_m: float = 0.08
    robot_radius_m: float = 0.15
    cell_m: float = 0.05
    mistake_rate: float = ranged(0.05, 0.0, 1.0, "fraction")
    collision_cost_m: float = 3.0
    memory: int = 150
    min_gain_m: float = 0.1
    high_memory: int = 60
    high_candidates: int = 30
    min_situations: int = 3
    replace_gain_m: float = 0.25
    waypoint_clearance_m: float = 0.4
    waypoint_cost_m: float = 1.0
    coarse_agreement: float = ranged(0.0, 0.0, 1.0, "fraction")
    coarse_slack_m: float = 0.1
    lookalike_step_m: float = ranged(0.2, 0.0, None, "m", low_open=True)
    lookalike_collision_slack: float = 0.05

    def __post_init__(self) -> None:
        check_fields(self)


# Where a decision point can be: from the own goal area to the target area, inside the side
# lines (the field is 6 x 4 m). The teacher looks for look-alike situations on a grid here.
_LOOKALIKE_X_M = (-2.6, 2.6)
_LOOKALIKE_Y_M = (-1.8, 1.8)

# What the robot would perceive standing at a pose on the current field, without noise (the
# scripted teacher's knowledge of the field; the experiment gives it the world's sonar).
FieldView = Callable[[Pose2D], Perception]


def _spread(items: list, n: int) -> list:
    """At most ``n`` of ``items``, evenly spread over all of them (not only the latest: the
    teacher weighs a correction on every kind of situation it has seen, whichever field
    configuration it saw last)."""
    if len(items) <= n:
        return items
    return [items[i] for i in np.linspace(0, len(items) - 1, n).round().astype(int)]


class ScriptedObstacleTeacher:
    """The scripted teacher (module docstring); ``observe`` before each decision's ``review``."""

    def __init__(self, config: TeacherConfig = TeacherConfig(), *, robot: RobotAlgorithms, seed: int = 0,
                 watch: Callable[[], FieldTruth] | None = None) -> None:
        self.config = config
        self.robot = robot
        # What a person at the field sees now (a simulated world's ``truth``); set per trial by
        # whoever runs training, read once per decision (``observe``).
        self.watch = watch
        self.rng = np.random.default_rng(seed)
        self._planners: dict[tuple[Obstacle, ...], FieldPlanner] = {}
        self._truth: FieldTruth | None = None
        self._perception: Perception | None = None
        self.interventions = {"correct": 0, "elaborate": 0, "withheld": 0, "mistakes": 0}
        # Situations met per (level, level state): what the teacher remembers of the field
        # each time the robot looked like this at a coarse resolution.
        self._seen: dict[tuple, list[tuple[FieldTruth, Perception]]] = {}
        # A first pass of watching without feedback fills that memory (the teacher has seen
        # the robot run before correcting it).
        self.watching_only = False
        self._best_cache: dict[tuple, float] = {}
        # High-resolution situations met: (high state, truth, perception).
        self._seen_high: list[tuple[np.ndarray, FieldTruth, Perception]] = []
        self._remembered: Perception | None = None
        # The current field as the robot would see it from anywhere (set per trial by whoever
        # runs training; None: the teacher knows only the situations it remembers).
        self.field_view: FieldView | None = None
        self._field_cache: dict[tuple[Obstacle, ...], tuple[list, dict[int, np.ndarray]]] = {}
        self._lookalike_cache: dict[tuple, dict] = {}

    def planner(self, obstacles: Sequence[Obstacle]) -> FieldPlanner:
        key = tuple(obstacles)
        if key not in self._planners:
            c = self.config
            self._planners[key] = FieldPlanner(key, inflate_m=c.robot_radius_m + c.clearance_m, cell_m=c.cell_m)
        return self._planners[key]

    def observe(self, perception: Perception) -> None:
        """A new decision point: the robot's ``perception`` (what it shows the teacher) and the
        field as the teacher sees it now (``watch``)."""
        if self.watch is None:
            raise RuntimeError("the teacher has no view of the field: set watch before observe()")
        self._truth, self._perception = self.watch(), perception

    # -- judgement -------------------------------------------------------------------------
    def _end_point(self, finest_action: np.ndarray) -> tuple[float, float]:
        return end_point(self.robot, self._truth, finest_action)

    def progress(self, finest_action: np.ndarray, *, waypoint: bool = False, ends_in_target: bool = False) -> float:
        """:func:`~teleop.teachers.obstacle_valuation.walk_value` of the walk in the current situation."""
        return walk_value(self.robot, self.planner(self._truth.obstacles), self._truth, finest_action,
                          config=self.config, waypoint=waypoint, ends_in_target=ends_in_target)

    def best_progress(self, length_cm: float) -> float:
        """The best progress any walk of this length could make (36 bearings)."""
        key = (id(self._truth), id(self._perception), round(float(length_cm), 1))
        if key not in self._best_cache:
            angles = np.linspace(-math.pi, math.pi, 36, endpoint=False)
            if len(self._best_cache) > 20000:
                self._best_cache.clear()
            self._best_cache[key] = max(self.progress(np.array([a, length_cm])) for a in angles)
        return self._best_cache[key]

    def is_good(self, finest_action: np.ndarray) -> bool:
        """The action stands: its walk is clear and makes at least ``accept_fraction`` of the
        best progress a walk of its length could make (or ends in the target area)."""
        pr = self.progress(finest_action)
        if pr <= -self.config.collision_cost_m:
            return False
        x1, y1 = self._end_point(finest_action)
        if goal_reached(Pose2D(x1, y1, 0.0)):
            return True
        if self.planner(self._truth.obstacles).clearance(np.array([x1]), np.array([y1]))[0] \
                < self.config.waypoint_clearance_m:
            return False  # the next decision would start next to an obstacle
        length = max(float(finest_action[1]), 30.0)
        return pr >= self.config.accept_fraction * self.best_progress(length)

    def candidates(self, level: int) -> list[np.ndarray]:
        """The level's expressible actions (level actions). At high: points the console can
        be clicked on, as bearings relative to the believed heading, kept inside the free
        space the robot sees (a corrected destination is a waypoint it can see is safe, so
        that the stored action is reused unchanged where the free space looks the same)."""
        R = self.robot.resolutions
        if level == HIGH:
            z = R.high_state(R.finest_state(self._perception))
            out = []
            for a in np.linspace(-math.pi / 2, math.pi / 2, 31):
                room = R.free_distance_cm(z, a) - R.REUSE_MARGIN_CM
                for d in (40.0, 70.0, 100.0, 130.0, 160.0, 200.0, 250.0):
                    if d <= room:
                        out.append(np.array([a, d]))
            return out
        return [np.array([float(s)]) for s in range(RESOLUTION_SLOTS[level])]

    def _situations(self, level: int, level_state: np.ndarray) -> list[tuple[FieldTruth, Perception]]:
        """The remembered situations in which a correction given now would be reused: those
        whose state at ``level`` is similar above the level's correction threshold (at medium
        that includes states one slot apart), up to ``memory`` per state."""
        R = self.robot.resolutions
        keys = [k for k in self._seen if k[0] == level]
        if not keys:
            return []
        states = np.array([k[1] for k in keys], dtype=float)
        sim = R.boolean_similarity(np.asarray(level_state, dtype=float), states)
        out: list[tuple[FieldTruth, Perception]] = []
        for k, s in zip(keys, sim):
            if s > R.CORRECTION_THRESHOLDS[level]:
                out.extend(self._seen[k])
        return _spread(out, self.config.memory)

    def _field_situations(self) -> tuple[list[tuple[FieldTruth, Perception]], dict[int, np.ndarray]]:
        """The situations the robot can meet on the current field, known from the field
        itself rather than from memory: a robot at every ``lookalike_step_m`` of a grid over
        the part of the field a decision point can be at (not inside an obstacle's inflated
        footprint, not already in the target area), facing the goal as every walk ends and
        every trial starts, perceiving without noise. With their states at low and medium.
        Cached per obstacle set."""
        R = self.robot.resolutions
        key = self._truth.obstacles
        if key not in self._field_cache:
            pl = self.planner(key)
            step = self.config.lookalike_step_m
            out = []
            for x in np.arange(_LOOKALIKE_X_M[0], _LOOKALIKE_X_M[1] + 1e-9, step):
                for y in np.arange(_LOOKALIKE_Y_M[0], _LOOKALIKE_Y_M[1] + 1e-9, step):
                    x, y = float(x), float(y)
                    pose = Pose2D(x, y, math.atan2(GOAL_CENTRE_XY_M[1] - y, GOAL_CENTRE_XY_M[0] - x))
                    if goal_reached(pose) or not math.isfinite(pl.cost_at(x, y)):
                        continue
                    out.append((replace(self._truth, robot_pose=pose, collided=False), self.field_view(pose)))
            states = {lvl: np.array([R.f_state(lvl)(R.finest_state(p)) for _, p in out]).reshape(len(out), -1)
                      for lvl in (LOW, MEDIUM)}
            if len(self._field_cache) > 64:
                self._field_cache.clear()
                self._lookalike_cache.clear()
            self._field_cache[key] = (out, states)
        return self._field_cache[key]

    def lookalikes(self, level: int, level_state: np.ndarray) -> list[tuple[FieldTruth, Perception]]:
        """The field situations (:meth:`_field_situations`) whose state at ``level`` is similar
        enough to ``level_state`` for a correction given now to be reused there: the same
        test as fig. 3.4's reuse (above the level's correction threshold). Empty without a
        ``field_view``."""
        R = self.robot.resolutions
        if self.field_view is None:
            return []
        situations, states = self._field_situations()
        if not situations:
            return []
        sim = R.boolean_similarity(np.asarray(level_state, dtype=float), states[level])
        return [s for s, v in zip(situations, sim) if v > R.CORRECTION_THRESHOLDS[level]]

    def _lookalike_record(self, level: int, level_state: np.ndarray) -> dict:
        key = (self._truth.obstacles, level, tuple(np.round(np.asarray(level_state, dtype=float), 3)))
        if key not in self._lookalike_cache:
            self._lookalike_cache[key] = {"situations": self.lookalikes(level, level_state), "values": {}}
        return self._lookalike_cache[key]

    def lookalike_values(self, level: int, level_state: np.ndarray, level_action: np.ndarray | None) -> np.ndarray:
        """:meth:`values` of a level action (None: the high-resolution algorithm, what
        elaborating leads to) on the look-alikes of ``level_state``, cached per (field, level,
        state, action). A walk there that enters the target area ends there (the look-alikes
        include the last metres before the goal, where a long walk would otherwise count as
        leaving the teacher's region)."""
        rec = self._lookalike_record(level, level_state)
        akey = None if level_action is None else tuple(np.asarray(level_action, dtype=float).ravel())
        if akey not in rec["values"]:
            if level_action is None:
                rec["values"][akey] = self.values(HIGH, None, rec["situations"], reuse=lambda p, a: None,
                                                  ends_in_target=True)
            else:
                rec["values"][akey] = self.values(level, level_action, rec["situations"], ends_in_target=True)
        return rec["values"][akey]

    def fits_lookalikes(self, level: int, level_state: np.ndarray, level_action: np.ndarray) -> bool:
        """Can this coarse correction carry every situation on the field that looks the same at
        this level (thesis 3.5: a coarse resolution covers only the part of the state space
        where its state tells enough; elsewhere the arbitrator elaborates, fig. 3.3)? On the
        look-alikes (:meth:`lookalikes`) it must

        - walk into an obstacle no more often than the high-resolution algorithm, what
          elaborating leads to, plus ``lookalike_collision_slack``; and
        - beat the model's action for this state by ``min_gain_m`` on average there (it
          replaces the model in all of them, so it must help more than it hurts).

        The situations the teacher remembers cannot show this: early in a session they all
        come from the start area, where the robot fails first. In the all-free low state with
        the goal ahead, "36 degrees left" is right at the start of config_a (a box hides just
        beyond the 120 cm threshold) and wrong in the open field, where that state is the
        commonest one. No look-alikes (a state not seen noise-free on this field): True, the
        other tests decide."""
        rec = self._lookalike_record(level, level_state)
        if not rec["situations"]:
            return True
        cost = self.config.collision_cost_m
        v = self.lookalike_values(level, level_state, level_action)
        v_finer = self.lookalike_values(level, level_state, None)
        v_model = self.lookalike_values(level, level_state, self.robot.model_for(level).pi_model(level_state))
        hit, hit_finer = float(np.mean(v <= -cost)), float(np.mean(v_finer <= -cost))
        return (hit <= hit_finer + self.config.lookalike_collision_slack
                and float(v.mean()) >= float(v_model.mean()) + self.config.min_gain_m)

    def _remember(self, level: int, level_state: np.ndarray) -> None:
        key = (level, tuple(np.round(np.asarray(level_state), 3)))
        self._seen.setdefault(key, []).append((self._truth, self._perception))

    def values(self, level: int, level_action: np.ndarray | None,
               situations: list[tuple[FieldTruth, Perception]], *, reuse=None,
               ends_in_target: bool = False) -> np.ndarray:
        """:meth:`progress` (as a waypoint) of a level action in each of ``situations`` (the
        correction will be reused in each of them). ``reuse(perception, action)`` gives the
        action as reuse would execute it there (None: the model acts there instead, valued
        as such). ``ends_in_target``: see :meth:`progress`."""
        return situation_values(self.robot, level, level_action, situations, planner=self.planner, config=self.config,
                                reuse=reuse, ends_in_target=ends_in_target)

    def mean_value(self, level: int, level_action: np.ndarray | None,
                   situations: list[tuple[FieldTruth, Perception]], *, reuse=None, worst: bool = False) -> float:
        """Mean of :meth:`values` over ``situations``. ``worst``: any collision among them
        makes the mean ``-collision_cost_m``."""
        v = self.values(level, level_action, situations, reuse=reuse)
        if worst and bool((v <= -self.config.collision_cost_m).any()):
            return -self.config.collision_cost_m
        return float(v.mean())

    def best_correction(self, level: int, level_state: np.ndarray, model_action: np.ndarray,
                        situations: list[tuple[FieldTruth, Perception]], *, reuse=None,
                        safe_in_all: bool = False, here_only: bool = True,
                        min_gain_m: float | None = None,
                        admissible: Callable[[np.ndarray], bool] | None = None) -> np.ndarray | None:
        """The level action, clear and making progress here, with the best mean value over
        ``situations`` (the current one last), if that beats the model action's mean value
        there by ``min_gain_m``: the correction will replace the model in all of them, so it
        must help more than it hurts. ``safe_in_all``: only actions whose walk is clear in
        every one of the situations (where the teacher could elaborate instead, a coarse
        correction must be a safe waypoint wherever it will be reused). None if there is no
        such action. ``here_only=False``: any action, clear here or not (weighing a reused
        correction again, the teacher goes by all the situations, not the latest one).
        ``admissible``: only level actions it accepts are tried."""
        R = self.robot.resolutions
        model_v = self.mean_value(level, model_action, situations)
        f_act = R.f_action(level)
        here = []
        for a in self.candidates(level):
            v = self.progress(f_act(a))
            if v > 0.0 or not here_only:
                here.append((v, a))
        # At high, only the most promising points here are tried on the other situations.
        here.sort(key=lambda t: -t[0])
        if level == HIGH:
            here = here[:self.config.high_candidates]
        best, best_v = None, -math.inf
        for _, a in here:
            if admissible is not None and not admissible(a):
                continue
            v = self.mean_value(level, a, situations, reuse=reuse, worst=safe_in_all)
            if v > best_v:
                best, best_v = a, v
        gain = self.config.min_gain_m if min_gain_m is None else min_gain_m
        if best is None or best_v < model_v + gain:
            return None
        return best

    def review(self, level: int, level_state: np.ndarray, level_action: np.ndarray, finest_action: np.ndarray, *,
               can_elaborate: bool, reused: bool = False) -> Feedback | None:
        if self._truth is None or self._perception is None:
            raise RuntimeError("observe() the decision point before review()")
        if self.watching_only:
            self._remember_decision()
            return None
        if level < HIGH:
            # A reused correction is weighed again on all the situations it is reused in (the
            # teacher sees which correction the robot reuses); a model action on this one.
            fb = None if self.is_good(finest_action) else self._review_coarse(
                level, level_state, level_action, can_elaborate=can_elaborate, reused=reused)
        else:
            fb = None if self.is_good(finest_action) else self._review_high(level_state, level_action)
        self._remember_decision()
        return fb

    def _remember_decision(self) -> None:
        """Remember this decision point at every resolution (the teacher sees the robot's
        whole state, so it knows how it looks at each level, whichever one acts): a later
        correction at any level is weighed on every situation it could be reused in."""
        R = self.robot.resolutions
        if self._remembered is self._perception:
            return
        self._remembered = self._perception
        finest = R.finest_state(self._perception)
        for level in (LOW, MEDIUM):
            self._remember(level, R.f_state(level)(finest))
        self._seen_high.append((R.high_state(finest), self._truth, self._perception))

    def _review_high(self, level_state: np.ndarray, level_action: np.ndarray) -> Feedback | None:
        """At high the teacher clicks the point that does best, as reuse would execute it
        (clipped to each situation's free space), over the remembered situations similar
        enough for the correction to be reused there and the current one."""
        R = self.robot.resolutions
        similar = []
        if self._seen_high:
            sim = R.high_similarity(level_state, np.array([z for z, _, _ in self._seen_high]))
            similar = [(t, p) for (_, t, p), v in zip(self._seen_high, sim) if v > R.CORRECTION_THRESHOLDS[HIGH]]
        similar = _spread(similar, self.config.high_memory)
        situations = similar + [(self._truth, self._perception)]

        def reuse(perception: Perception, action: np.ndarray) -> np.ndarray | None:
            return R.clip_to_free_space(R.high_state(R.finest_state(perception)), action)

        best = self.best_correction(HIGH, level_state, level_action, situations, reuse=reuse)
        if best is None:
            self.interventions["withheld"] += 1
            return None
        return self._correct(HIGH, best)

    def _review_coarse(self, level: int, level_state: np.ndarray, level_action: np.ndarray, *,
                       can_elaborate: bool, reused: bool = False) -> Feedback | None:
        """The model's slot is bad here. The teacher corrects with the slot that does best over
        the situations that looked the same at this resolution (remembered and current) if it
        beats the model there -- where it could elaborate, among the slots that also suit the
        look-alike situations on the field (:meth:`fits_lookalikes`); otherwise the reason is
        one this resolution cannot tell apart and the teacher elaborates, or, without a finer
        resolution, says nothing.

        A reused correction (``reused``) is weighed on those situations again: replaced by a
        better correction, or by the model's own slot, whichever does better where it is
        reused (a mistake, or one that does not suit them all; the latest demonstration wins
        an exact tie). At execution a correction is found before any elaboration (fig. 3.4),
        so only a correction can replace it."""
        situations = self._situations(level, level_state) + [(self._truth, self._perception)]
        if reused:
            old_v = self.mean_value(level, level_action, situations)
            best = self.best_correction(level, level_state, level_action, situations, here_only=False,
                                        min_gain_m=self.config.replace_gain_m)
            model_action = self.robot.model_for(level).pi_model(level_state)
            model_v = self.mean_value(level, model_action, situations)
            if model_v > old_v + self.config.replace_gain_m and (
                    best is None or model_v >= self.mean_value(level, best, situations)):
                best = model_action
            if best is None or np.array_equal(best, level_action):
                return None  # the reused correction stands
            return self._correct(level, best)
        admissible = None
        if can_elaborate and self.field_view is not None:
            def admissible(a: np.ndarray) -> bool:
                return self.fits_lookalikes(level, level_state, a)
        best = self.best_correction(level, level_state, level_action, situations, safe_in_all=can_elaborate,
                                    admissible=admissible)
        if best is not None and can_elaborate and len(situations) < self.config.min_situations:
            # Too little seen of this coarse state to trust a correction in all of them.
            best = None
        if best is not None and can_elaborate and not self._coarse_fix(level, level_state, best, situations):
            best = None
        if best is None:
            if can_elaborate:
                self.interventions["elaborate"] += 1
                return Feedback(ELABORATE)
            self.interventions["withheld"] += 1
            return None
        return self._correct(level, best)

    def _coarse_fix(self, level: int, level_state: np.ndarray, correction: np.ndarray,
                    situations: list[tuple[FieldTruth, Perception]]) -> bool:
        """Where it could elaborate instead, is ``correction`` a patch this resolution can
        carry (thesis 3.5: a coarse resolution covers the part of the state space where its
        state tells enough; elsewhere the arbitrator elaborates)? Two tests over the
        situations that look like this at this level (the first is off with the default
        ``coarse_agreement = 0``):

        - the model's error is *systematic* at this resolution: the correction does at least
          as well as the model's action (within ``min_gain_m``) in at least
          ``coarse_agreement`` of them. Otherwise the model is right in many of them and
          wrong in some, a difference this state cannot tell. A mean over the situations
          does not see that: in the all-free low state with the goal ahead, "forward" is
          worth -3 m where a box is hidden just beyond the 120 cm threshold (a trial start
          in config_a) and "36 degrees left" wins the mean, yet reused in every all-free
          state (the commonest one in evaluation) it sent the robot into walls and
          obstacles it never met in training. Elaborating keeps the model's forward where
          it is right and lets the finer resolution see the box;
        - reused there, it does at least as well on average as the finest resolution's
          algorithm would (minus ``coarse_slack_m``): elaborating would cost nothing in
          success, and a coarse correction doing worse than it gives away what MRM+C
          gains over MRTE (at execution it is found before any elaboration, fig. 3.4)."""
        v_fix = self.values(level, correction, situations)
        if self.config.coarse_agreement > 0.0:
            v_model = self.values(level, self.robot.model_for(level).pi_model(level_state), situations)
            if float(np.mean(v_fix >= v_model - self.config.min_gain_m)) < self.config.coarse_agreement:
                return False
        finer_v = self.mean_value(HIGH, None, situations, reuse=lambda p, a: None)
        return float(v_fix.mean()) >= finer_v - self.config.coarse_slack_m

    def _correct(self, level: int, best: np.ndarray) -> Feedback:
        self.interventions["correct"] += 1
        if self.rng.random() < self.config.mistake_rate:
            # The wrong button: a correction the teacher meant to give, with a random action.
            self.interventions["mistakes"] += 1
            return Feedback(CORRECT, self._random_action(level))
        return Feedback(CORRECT, best)

    def _random_action(self, level: int) -> np.ndarray:
        if level == HIGH:
            return np.array([self.rng.uniform(-math.pi / 2, math.pi / 2), self.rng.uniform(40.0, 200.0)])
        return np.array([float(self.rng.integers(RESOLUTION_SLOTS[level]))])
