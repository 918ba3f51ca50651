"""A scripted obstacle-avoidance teacher: plays the human of thesis 6.1.4 / 7.1 in training.

It has privileged knowledge (what the thesis's modified console shows the teacher: the true
obstacle positions and the robot's true pose) and a path planner on the field: a grid
Dijkstra from the goal area gives the true cost-to-go (path length around the obstacles,
inflated by the robot's radius plus a safety margin). For the robot's proposed destination
it predicts where the robot will really end (the belief-planned displacement applied to the
true pose) and judges:

- *good*: the straight walk there is clear (also from starts ``robust_m`` to either side) and
  its progress (the drop in cost-to-go) is at least ``accept_fraction`` of the best progress
  a walk of the same length could make. Good actions stand (no feedback).
- At low and medium, when the reason an action is bad is invisible at this resolution
  (nothing shows occupied, or the walk is unsafe although its slot and both neighbours show
  free) the teacher *elaborates* where a finer resolution is allowed; otherwise it
  *corrects* with the slot that is good here and good in the largest share of the earlier
  situations (up to ``memory``; a first watching-only pass fills them) in which the robot's
  state at this resolution looked the same -- if that share is at least half and beats the
  model action's share by ``min_gain``, since the correction will be reused in all of them;
  failing that it elaborates, or, without a finer resolution, says nothing.
- At high it clicks the point with the most progress per second among those that are good
  here and in the remembered high-resolution situations similar enough for the correction
  to be reused there (same share test), else says nothing.

With probability ``mistake_rate`` per correction it presses a wrong (random) button of the
current resolution instead, as a human teacher sometimes does.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robot_side.mc.demonstrations import CORRECT, ELABORATE
from robot_side.tasks.field_types import FieldTruth, Obstacle, Perception, Pose2D
from robot_side.tasks.obstacle import resolutions as R
from robot_side.tasks.obstacle.arbitrator import Feedback

GOAL_CENTRE_XY_M = (3.0, 0.0)
# Thesis 6.1: the task is done within 1 m of the opponent goal.
GOAL_REACHED_M = 1.0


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
        memory: how many earlier situations with the same coarse state a correction must
            also suit.
        min_gain: a coarse correction must be good in this much larger a share of those
            situations than the model's action.
        high_memory: how many earlier high-resolution situations are remembered.
        high_candidates: how many of the best high-resolution points are tried on them.
        robust_m: an action is judged from the true start and from starts this far to
            either side (what similar-looking states will meet when it is reused).
    """

    accept_fraction: float = 0.6
    clearance_m: float = 0.08
    robot_radius_m: float = 0.15
    cell_m: float = 0.05
    mistake_rate: float = 0.05
    robust_m: float = 0.15
    memory: int = 12
    min_gain: float = 0.2
    high_memory: int = 60
    high_candidates: int = 25

    def __post_init__(self) -> None:
        if not 0.0 < self.accept_fraction <= 1.0:
            raise ValueError(f"accept_fraction = {self.accept_fraction}: must be in (0, 1]")
        if not 0.0 <= self.mistake_rate <= 1.0:
            raise ValueError(f"mistake_rate = {self.mistake_rate}: must be in [0, 1]")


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


def goal_reached(pose: Pose2D) -> bool:
    return math.hypot(pose.x_m - GOAL_CENTRE_XY_M[0], pose.y_m - GOAL_CENTRE_XY_M[1]) < GOAL_REACHED_M


class ScriptedObstacleTeacher:
    """The scripted teacher (module docstring); ``observe`` before each decision's ``review``."""

    def __init__(self, config: TeacherConfig = TeacherConfig(), *, seed: int = 0) -> None:
        self.config = config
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

    def planner(self, obstacles: Sequence[Obstacle]) -> FieldPlanner:
        key = tuple(obstacles)
        if key not in self._planners:
            c = self.config
            self._planners[key] = FieldPlanner(key, inflate_m=c.robot_radius_m + c.clearance_m, cell_m=c.cell_m)
        return self._planners[key]

    def observe(self, truth: FieldTruth, perception: Perception) -> None:
        self._truth, self._perception = truth, perception

    # -- judgement -------------------------------------------------------------------------
    def _end_point(self, finest_action: np.ndarray) -> tuple[float, float]:
        """Where the robot really ends: the displacement it plans from its belief, from the truth."""
        believed = self._perception.believed_pose
        true = self._truth.robot_pose
        dx, dy = R.destination(believed, finest_action)
        return true.x_m + dx - believed.x_m, true.y_m + dy - believed.y_m

    def progress(self, finest_action: np.ndarray) -> float:
        """Drop in true cost-to-go of the walk, the worst over small shifts of the start
        (``robust_m``): a correction is reused in every state that looks the same, so the
        teacher only calls an action good if it also works from a little to either side.
        -inf when any of those walks is not clear."""
        pl = self.planner(self._truth.obstacles)
        true = self._truth.robot_pose
        x1, y1 = self._end_point(finest_action)
        radius = self.config.robot_radius_m + self.config.clearance_m
        r = self.config.robust_m
        worst = math.inf
        for ox, oy in ((0.0, 0.0), (r, 0.0), (-r, 0.0), (0.0, r), (0.0, -r)):
            x0, y0, xe, ye = true.x_m + ox, true.y_m + oy, x1 + ox, y1 + oy
            if not pl.segment_clear(x0, y0, xe, ye, radius_m=radius):
                return -math.inf
            end = 0.0 if goal_reached(Pose2D(xe, ye, 0.0)) else pl.cost_at(xe, ye)
            start = pl.cost_at(x0, y0)
            if not math.isfinite(end):
                return -math.inf
            if not math.isfinite(start):
                start = end + math.hypot(xe - x0, ye - y0)
            worst = min(worst, start - end)
        return worst

    def best_progress(self, length_cm: float) -> float:
        """The best progress any clear walk of this length could make (36 bearings)."""
        key = (id(self._truth), id(self._perception), round(float(length_cm), 1))
        if key not in self._best_cache:
            angles = np.linspace(-math.pi, math.pi, 36, endpoint=False)
            if len(self._best_cache) > 20000:
                self._best_cache.clear()
            self._best_cache[key] = max(self.progress(np.array([a, length_cm])) for a in angles)
        return self._best_cache[key]

    def candidates(self, level: int) -> list[np.ndarray]:
        """The level's expressible actions (level actions)."""
        if level == R.HIGH:
            # Bearings relative to the robot's believed heading, as the console shows them.
            return [np.array([a, d]) for a in np.linspace(-math.pi, math.pi, 48, endpoint=False)
                    for d in (40.0, 70.0, 100.0, 130.0, 160.0, 200.0, 250.0)]
        return [np.array([float(s)]) for s in range(R.LEVEL_SLOTS[level])]

    def best_at(self, level: int) -> tuple[np.ndarray, float]:
        f_act = R.f_action(level)
        best, best_p = None, -math.inf
        for a in self.candidates(level):
            pr = self.progress(f_act(a))
            if level == R.HIGH and math.isfinite(pr):
                # At high the teacher clicks the point that makes the most progress per second.
                pr_rank = pr / (f_act(a)[1] / 100.0 + 0.5)
            else:
                pr_rank = pr
            if best is None or pr_rank > best_p:
                best, best_p = a, pr_rank
        return best, self.progress(f_act(best))

    def _situations(self, level: int, level_state: np.ndarray) -> list[tuple[FieldTruth, Perception]]:
        key = (level, tuple(np.round(np.asarray(level_state), 3)))
        return self._seen.get(key, [])[-self.config.memory:]

    def good_fraction(self, level: int, level_action: np.ndarray,
                      situations: list[tuple[FieldTruth, Perception]]) -> float:
        """Fraction of ``situations`` in which the level action would be good."""
        if not situations:
            return 0.0
        here = (self._truth, self._perception)
        good = 0
        for truth, perception in situations:
            self._truth, self._perception = truth, perception
            good += self.is_good(R.f_action(level)(level_action))
        self._truth, self._perception = here
        return good / len(situations)

    def _remember(self, level: int, level_state: np.ndarray) -> None:
        key = (level, tuple(np.round(np.asarray(level_state), 3)))
        self._seen.setdefault(key, []).append((self._truth, self._perception))

    def best_robust_at(self, level: int, level_state: np.ndarray, model_action: np.ndarray) -> np.ndarray | None:
        """The level action, good here, that is good in the largest share of the remembered
        situations that looked the same at ``level`` (the current one included), if that share
        beats the model action's by ``min_gain``: the correction will replace the model in all
        of them, so it must help more often than it hurts. None if there is no such action."""
        situations = self._situations(level, level_state) + [(self._truth, self._perception)]
        base = self.good_fraction(level, model_action, situations)
        best, best_share = None, -1.0
        for a in self.candidates(level):
            if not self.is_good(R.f_action(level)(a)):
                continue
            share = self.good_fraction(level, a, situations)
            if share > best_share:
                best, best_share = a, share
        if best is None or best_share < base + self.config.min_gain or best_share < 0.5:
            return None
        return best

    def is_good(self, finest_action: np.ndarray) -> bool:
        pr = self.progress(finest_action)
        if not math.isfinite(pr):
            return False
        x1, y1 = self._end_point(finest_action)
        if goal_reached(Pose2D(x1, y1, 0.0)):
            return True
        length = max(float(finest_action[1]), 30.0)
        return pr >= self.config.accept_fraction * self.best_progress(length)

    def review(self, level: int, level_state: np.ndarray, level_action: np.ndarray, finest_action: np.ndarray, *,
               can_elaborate: bool) -> Feedback | None:
        if self._truth is None or self._perception is None:
            raise RuntimeError("observe() the decision point before review()")
        if self.watching_only:
            if level < R.HIGH:
                self._remember(level, level_state)
            return None
        if level < R.HIGH:
            fb = None if self.is_good(finest_action) else self._review_coarse(
                level, level_state, level_action, finest_action, can_elaborate=can_elaborate)
            self._remember(level, level_state)
            return fb
        fb = None if self.is_good(finest_action) else self._review_high(level_state, finest_action)
        self._seen_high.append((np.asarray(level_state, dtype=float).copy(), self._truth, self._perception))
        return fb

    def _review_high(self, level_state: np.ndarray, finest_action: np.ndarray) -> Feedback | None:
        """At high the teacher clicks the point that makes the most progress per second among
        those that also work in most remembered situations similar enough for the correction
        to be reused there (and clearly more often than the model's own actions there)."""
        from robot_side.tasks.obstacle.models import HighModel

        similar = [(t, p) for z, t, p in self._seen_high[-self.config.high_memory:]
                   if R.high_similarity(level_state, z[None, :])[0] > R.CORRECTION_THRESHOLDS[R.HIGH]]
        situations = similar + [(self._truth, self._perception)]
        here = (self._truth, self._perception)
        model, base_good = HighModel(), 0
        for t, p in situations:
            self._truth, self._perception = t, p
            base_good += self.is_good(model.pi_model(R.f_state(R.HIGH)(R.finest_state(p))))
        self._truth, self._perception = here
        base = base_good / len(situations)
        ranked = []
        for i, a in enumerate(self.candidates(R.HIGH)):
            pr = self.progress(a)
            if math.isfinite(pr) and self.is_good(a):
                ranked.append((-pr / (a[1] / 100.0 + 0.5), i, a))
        ranked.sort(key=lambda t: (t[0], t[1]))
        for _, _, a in ranked[:self.config.high_candidates]:
            share = self.good_fraction(R.HIGH, a, situations)
            if share >= max(0.5, base + self.config.min_gain) or len(situations) == 1:
                return self._correct(R.HIGH, a)
        self.interventions["withheld"] += 1
        return None

    def _review_coarse(self, level: int, level_state: np.ndarray, level_action: np.ndarray,
                       finest_action: np.ndarray, *, can_elaborate: bool) -> Feedback | None:
        unsafe = not math.isfinite(self.progress(finest_action))
        occupied = np.asarray(level_state)[:R.LEVEL_SLOTS[level]] > 0.5
        slot = int(round(float(np.asarray(level_action).reshape(-1)[0])))
        near = occupied[max(0, slot - 1):slot + 2].any()
        # The reason is invisible at this resolution when nothing shows occupied, or the walk
        # is unsafe although its slot and both neighbours show free: a correction would teach
        # the level something it cannot see, in every state that looks the same.
        # With a finer resolution at hand the teacher elaborates then; without one it still
        # corrects a walk into an unseen obstacle when some slot shows occupied (the
        # majority test of best_robust_at keeps such a correction from doing more harm than
        # good), but never in a state that shows nothing at all.
        invisible = (not occupied.any()) or (unsafe and not near and can_elaborate)
        best = None if invisible else self.best_robust_at(level, level_state, level_action)
        if best is None:
            if can_elaborate:
                self.interventions["elaborate"] += 1
                return Feedback(ELABORATE)
            self.interventions["withheld"] += 1
            return None
        return self._correct(level, best)

    def _correct(self, level: int, best: np.ndarray) -> Feedback:
        self.interventions["correct"] += 1
        if self.rng.random() < self.config.mistake_rate:
            # The wrong button: a correction the teacher meant to give, with a random action.
            self.interventions["mistakes"] += 1
            return Feedback(CORRECT, self._random_action(level))
        return Feedback(CORRECT, best)

    def _random_action(self, level: int) -> np.ndarray:
        if level == R.HIGH:
            return np.array([self.rng.uniform(-math.pi / 2, math.pi / 2), self.rng.uniform(40.0, 200.0)])
        return np.array([float(self.rng.integers(R.LEVEL_SLOTS[level]))])
