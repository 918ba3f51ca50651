"""The three detail resolutions of MRM+C obstacle avoidance (thesis 6.1.1-6.1.3).

The *finest state* (thesis 6.1: the 15 free-space slot distances in centimetres, plus the
position of the opponent goal with respect to the robot) is the vector::

    [dist_0 .. dist_14 (cm), goal_0 .. goal_14 (0/1), goal_distance_cm, goal_angle_rad]

slot 0 the rightmost (robot_side.link.task_wire). ``goal_angle_rad`` is the bearing of the opponent goal's
centre from the believed pose (fig. 6.6's getGoalAngle), ``goal_distance_cm`` the believed
distance to it (the occupancy threshold min(120, 0.7 x dist_goal)).

Level states (``f_state``):

- low: 5 slots of 36 deg, each covering exactly three finest slots;
- medium: 9 slots of 20 deg (180 / 9, the "same principles" with nine slots); a medium slot
  covers finest slots partially (20 is not a multiple of 12), so its distance is the
  overlap-weighted average of the finest slots it covers;
- both: ``[occupied_0 .. occupied_{n-1}, goal_slot]``; a slot is occupied when that average
  is below 120 cm, or below min(120, 0.7 x goal distance) when one of the finest slots it
  covers faces the opponent goal. ``goal_slot`` is the level slot containing the goal's
  bearing, clamped to the end slots when the goal is behind (fig. 6.5 needs one);
- high: the finest state, except that goal-facing slots that see the goal itself read the
  maximum free distance (:func:`high_state`).

Actions: low/medium: a slot index; high: ``(angle_rad, distance_cm)`` relative to the robot.
``f_action`` maps a level's action to the finest action ``(angle_rad, distance_cm)`` and
:func:`destination` is calculateGlobalPoint of figs. 6.4-6.6, the field-coordinates
destination. The thesis stores the high-resolution teacher's action as the clicked field
point; we store it relative to the robot (converted at record time), so a reused high
correction means "go there from here" instead of a fixed field point (why: a similar state
elsewhere on the field would otherwise send the robot to a point that has nothing to do with
where it stands). Reusing it, the high resolution clips the distance to the free space the
robot sees now (:func:`clip_to_free_space`, the reuse "combining the demonstration with the
current state" of thesis 3.5.4), so a reused destination never lies beyond a seen obstacle.

Similarities (fig. 3.4's getSimilarity, one per state representation, after thesis fig. 5.6):
``high_similarity`` aligns the distance vectors on their goal slots and averages the absolute
differences (in metres), similarity = exp(-K diff^2), K = 5; the elaboration database uses the
same one (thesis 1.x: "the elaboration demonstration sharing the same state similarity
function with the highest detail resolution"). ``boolean_similarity`` counts mismatching
slots plus the goal-slot offset, over the number of slots, with the same kernel. Exact ties
go to the most recent demonstration (the teacher's latest word on that state).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from robot_side.link.field_geometry import (  # noqa: F401
    N_SLOTS,
    OPPONENT_GOAL_X_M,
    SLOT_CENTRES_RAD,
    SLOT_WIDTH_RAD,
    Pose2D,
    wrap_angle,
)
# The resolutions' indices, names and slot counts are the wire's (the console shows them).
from robot_side.link.task_wire import (  # noqa: F401
    HIGH,
    LOW,
    MAX_FREE_DISTANCE_M,
    MEDIUM,
    RESOLUTION_NAMES,
    RESOLUTION_SLOTS,
    Perception,
)

# Thesis 6.1.1: a slot is occupied below this average free distance...
OCCUPANCY_THRESHOLD_CM = 120.0
# ...or below this fraction of the goal distance (capped at 120) when it faces the goal.
GOAL_THRESHOLD_FRACTION = 0.7
# Figs. 6.4, 6.5 (and 6.6 for a goal behind the robot): the fixed walking distance.
DEST_DISTANCE_CM = 120.0
# Fig. 5.6's kernel coefficient and the substitution threshold tau (thesis 5.4).
SIMILARITY_K = 5.0
CORRECTION_THRESHOLD = 0.9
# Fig. 3.4's getCorrectionThreshold(resolution): tau at the boolean levels; lower at high,
# whose distance states differ a lot between two scans of the same place under noise
# (+-40 % per slot at heavy uncertainty). 0.7 (mean aligned difference < 0.27 m) lets a
# high correction be reused in the noisy rescans of the situation it was given in; that is
# safe because the high reuse never walks past what the robot sees now
# (clip_to_free_space), and the teacher weighs each correction on every remembered
# situation above this threshold. (At 0.85, < 0.18 m, high M+C reused a correction in
# 18-28 % of its decisions and beat the high algorithm by 2-4 points; at 0.7 in 44-52 %,
# by 7-14 points, seeds 0-2; thesis 7.3: 72 % vs 76 %.)
CORRECTION_THRESHOLDS: tuple[float, float, float] = (CORRECTION_THRESHOLD, CORRECTION_THRESHOLD, 0.7)
# The elaboration threshold (fig. 3.4's getElaborationThreshold) is lower than tau: an
# elaborate command is a weaker commitment than a substitute action (the finer level still
# decides), and finest states of the same situation differ a lot under free-space noise.
ELABORATION_THRESHOLD = 0.4

FINEST_DIM = 2 * N_SLOTS + 2
_GOAL_DIST = 2 * N_SLOTS
_GOAL_ANGLE = 2 * N_SLOTS + 1
FINEST_STATE_NAMES: tuple[str, ...] = (
    tuple(f"dist_{i}_cm" for i in range(N_SLOTS)) + tuple(f"goal_{i}" for i in range(N_SLOTS))
    + ("goal_distance_cm", "goal_angle_rad"))
ACTION_NAMES: tuple[tuple[str, ...], ...] = (("slot",), ("slot",), ("angle_rad", "distance_cm"))


def resolution_state_names(level: int) -> tuple[str, ...]:
    if level == HIGH:
        return FINEST_STATE_NAMES
    return tuple(f"occupied_{i}" for i in range(RESOLUTION_SLOTS[level])) + ("goal_slot",)


def slot_centres_rad(level: int) -> np.ndarray:
    """Centre bearings of a level's slots, rightmost first, over the front 180 degrees."""
    n = RESOLUTION_SLOTS[level]
    width = math.pi / n
    return np.array([-math.pi / 2 + width * (i + 0.5) for i in range(n)])


def _overlap_weights(n: int) -> np.ndarray:
    """(n, 15): row k = fraction of level slot k's arc covered by each finest slot."""
    width = math.pi / n
    w = np.zeros((n, N_SLOTS))
    for k in range(n):
        lo, hi = -math.pi / 2 + width * k, -math.pi / 2 + width * (k + 1)
        for i in range(N_SLOTS):
            a = SLOT_CENTRES_RAD[i] - SLOT_WIDTH_RAD / 2
            b = a + SLOT_WIDTH_RAD
            w[k, i] = max(0.0, min(hi, b) - max(lo, a))
        w[k] /= w[k].sum()
    return w


_WEIGHTS: tuple[np.ndarray, np.ndarray] = (_overlap_weights(RESOLUTION_SLOTS[LOW]), _overlap_weights(RESOLUTION_SLOTS[MEDIUM]))
_CENTRES: tuple[np.ndarray, ...] = tuple(slot_centres_rad(r) for r in range(3))


def goal_angle_rad(pose: Pose2D) -> float:
    """Bearing of the opponent goal's centre from ``pose``, wrapped to [-pi, pi)."""
    return wrap_angle(math.atan2(0.0 - pose.y_m, OPPONENT_GOAL_X_M - pose.x_m) - pose.theta_rad)


def finest_state(perception: Perception) -> np.ndarray:
    """The finest state vector (module docstring) of a perception (believed, never truth)."""
    fs = perception.free_space
    out = np.empty(FINEST_DIM)
    out[:N_SLOTS] = np.asarray(fs.distances_m, dtype=float) * 100.0
    out[N_SLOTS:2 * N_SLOTS] = np.asarray(fs.goal_flags, dtype=float)
    out[_GOAL_DIST] = float(fs.goal_distance_m) * 100.0
    out[_GOAL_ANGLE] = goal_angle_rad(perception.believed_pose)
    return out


def make_finest_state(distances_cm, *, goal_angle_rad: float, goal_distance_cm: float,
                      goal_flags=None) -> np.ndarray:
    """A finest state built by hand (tests, the teacher); goal flags default to the slot
    containing ``goal_angle_rad``."""
    out = np.empty(FINEST_DIM)
    out[:N_SLOTS] = np.asarray(distances_cm, dtype=float).reshape(N_SLOTS)
    if goal_flags is None:
        flags = np.abs(SLOT_CENTRES_RAD - goal_angle_rad) <= SLOT_WIDTH_RAD / 2
    else:
        flags = np.asarray(goal_flags, dtype=bool).reshape(N_SLOTS)
    out[N_SLOTS:2 * N_SLOTS] = flags
    out[_GOAL_DIST] = goal_distance_cm
    out[_GOAL_ANGLE] = goal_angle_rad
    return out


def goal_slot(goal_angle: float, level: int) -> int:
    """The level slot whose arc holds ``goal_angle`` (clamped to the end slots if behind)."""
    n = RESOLUTION_SLOTS[level]
    k = int(math.floor((goal_angle + math.pi / 2) / (math.pi / n)))
    return min(max(k, 0), n - 1)


def boolean_state(finest: np.ndarray, level: int) -> np.ndarray:
    """getBooleanState(level): True = occupied (thesis 6.1.1 thresholds)."""
    w = _WEIGHTS[level]
    dist = w @ finest[:N_SLOTS]
    faces_goal = (w > 0) @ (finest[N_SLOTS:2 * N_SLOTS] > 0.5)
    goal_thr = min(OCCUPANCY_THRESHOLD_CM, GOAL_THRESHOLD_FRACTION * finest[_GOAL_DIST])
    thr = np.where(faces_goal, goal_thr, OCCUPANCY_THRESHOLD_CM)
    return dist < thr


def high_state(finest: np.ndarray) -> np.ndarray:
    """f_state(HIGH): the finest state, with the goal seen as free space.

    The sonar sees the goal frame like any non-green thing, so a goal-facing slot reads about
    the goal distance. The goal is where the robot goes, not an obstacle: a goal-facing slot
    that reads at least 0.7 x the goal distance (the same test that frees goal-facing slots
    at low and medium, thesis 6.1.1) reads the maximum free distance here. Without this the
    fig. 6.6 algorithm, which looks only at free distances, turns away from the goal as
    soon as the goal is nearer than the side walls.
    """
    out = np.asarray(finest, dtype=float).copy()
    goal_free = (out[N_SLOTS:2 * N_SLOTS] > 0.5) & (out[:N_SLOTS] >= GOAL_THRESHOLD_FRACTION * out[_GOAL_DIST])
    out[:N_SLOTS][goal_free] = MAX_FREE_DISTANCE_M * 100.0
    return out


def f_state(level: int) -> Callable[[np.ndarray], np.ndarray]:
    """finest state -> the state at ``level``."""
    if level == HIGH:
        return high_state

    def mapping(finest: np.ndarray) -> np.ndarray:
        finest = np.asarray(finest, dtype=float)
        occ = boolean_state(finest, level).astype(float)
        return np.append(occ, float(goal_slot(finest[_GOAL_ANGLE], level)))
    return mapping


def f_action(level: int) -> Callable[[np.ndarray], np.ndarray]:
    """The level's action -> the finest action (angle_rad, distance_cm) relative to the robot."""
    if level == HIGH:
        return lambda action: np.asarray(action, dtype=float).reshape(2).copy()
    centres = _CENTRES[level]

    def mapping(action: np.ndarray) -> np.ndarray:
        slot = int(round(float(np.asarray(action, dtype=float).reshape(-1)[0])))
        slot = min(max(slot, 0), len(centres) - 1)
        return np.array([centres[slot], DEST_DISTANCE_CM])
    return mapping


def destination(pose: Pose2D, finest_action: np.ndarray) -> tuple[float, float]:
    """calculateGlobalPoint(destAngle, destDistance): field coordinates (m) from ``pose``."""
    angle, dist_cm = float(finest_action[0]), float(finest_action[1])
    a = pose.theta_rad + angle
    return pose.x_m + dist_cm / 100.0 * math.cos(a), pose.y_m + dist_cm / 100.0 * math.sin(a)


def relative_action(pose: Pose2D, x_m: float, y_m: float) -> np.ndarray:
    """A field point as the high resolution's (angle_rad, distance_cm) from ``pose``."""
    dx, dy = x_m - pose.x_m, y_m - pose.y_m
    return np.array([wrap_angle(math.atan2(dy, dx) - pose.theta_rad), 100.0 * math.hypot(dx, dy)])


# High-resolution correction reuse (f_reuse, thesis 3.5.4: the reuse may combine the
# demonstration with the current state): a reused destination is cut short where the
# current free space ends, keeping the robot's radius plus a margin from what it sees.
REUSE_MARGIN_CM = 40.0
# A reused high correction that leaves less than this to walk is not reused (the model acts).
REUSE_MIN_DISTANCE_CM = 30.0


def free_distance_cm(high_level_state: np.ndarray, angle_rad: float) -> float:
    """Free distance (cm) along a relative bearing: the least of the finest slot holding it
    and its two neighbours (a walk there sweeps the robot's width through them); a bearing
    outside the front 180 degrees is unseen, 0."""
    if abs(angle_rad) > math.pi / 2 + 1e-9:
        return 0.0
    i = min(max(math.floor((angle_rad + math.pi / 2) / SLOT_WIDTH_RAD), 0), N_SLOTS - 1)
    d = np.asarray(high_level_state, dtype=float)[:N_SLOTS]
    return float(d[max(0, i - 1):i + 2].min())


def clip_to_free_space(high_level_state: np.ndarray, action: np.ndarray) -> np.ndarray | None:
    """f_reuse at high: the stored (angle_rad, distance_cm) with the distance clipped to the
    current free space minus REUSE_MARGIN_CM; None when that leaves too little to walk."""
    angle, dist = float(action[0]), float(action[1])
    room = free_distance_cm(high_level_state, angle) - REUSE_MARGIN_CM
    dist = min(dist, room)
    if dist < REUSE_MIN_DISTANCE_CM:
        return None
    return np.array([angle, dist])


def slot_action(level: int, angle_rad: float) -> int:
    """The level slot nearest a relative bearing (the console's radio buttons)."""
    return int(np.argmin(np.abs(_CENTRES[level] - angle_rad)))


# -- similarities (fig. 3.4's getSimilarity), signature of robot_side.mc SIMILARITIES --------


def _recency(n: int) -> np.ndarray:
    # Exact ties go to the latest demonstration; far below any meaningful difference.
    return np.arange(n) * (1e-9 / max(n, 1))


def high_similarity(state: np.ndarray, states: np.ndarray, *, k: float = SIMILARITY_K) -> np.ndarray:
    """Fig. 5.6 on finest states: goal-slot-aligned mean |d_curr - d_demo| (m), exp(-k diff^2)."""
    state = np.asarray(state, dtype=float)
    states = np.atleast_2d(np.asarray(states, dtype=float))
    n = N_SLOTS
    d_cur = state[:n] / 100.0
    d_demo = states[:, :n] / 100.0
    ga = state[_GOAL_ANGLE]
    if ga < -math.pi / 2 or ga > math.pi / 2:
        diff = np.mean(np.abs(d_demo - d_cur), axis=1)
    else:
        g_cur = goal_slot(ga, HIGH)
        g_demo = np.clip(np.floor((states[:, _GOAL_ANGLE] + math.pi / 2) / (math.pi / n)), 0, n - 1).astype(int)
        diff = np.empty(len(states))
        # Both while-loops of fig. 5.6: the goal slots pair up and so does every slot pair at
        # the same offset from them; the goal pair is counted twice, as there. One pass per
        # distinct goal-slot offset among the demonstrations.
        for shift in np.unique(g_demo - g_cur):
            rows = np.flatnonzero(g_demo - g_cur == shift)
            lo, hi = max(0, -shift), min(n, n - shift)
            seg = np.abs(d_cur[lo:hi][None, :] - d_demo[rows, lo + shift:hi + shift]).sum(axis=1)
            goal_pair = np.abs(d_cur[g_cur] - d_demo[rows, g_cur + shift])
            diff[rows] = (seg + goal_pair) / (hi - lo + 1)
    return np.exp(-k * diff ** 2) + _recency(len(states))


def boolean_similarity(state: np.ndarray, states: np.ndarray, *, k: float = SIMILARITY_K) -> np.ndarray:
    """Low/medium: (mismatching slots + |goal slot offset|) / n slots, exp(-k diff^2)."""
    state = np.asarray(state, dtype=float)
    states = np.atleast_2d(np.asarray(states, dtype=float))
    n = state.shape[0] - 1
    mismatch = np.sum(np.abs(states[:, :n] - state[:n]) > 0.5, axis=1)
    diff = (mismatch + np.abs(states[:, n] - state[n])) / n
    return np.exp(-k * diff ** 2) + _recency(len(states))


SIMILARITY_NAMES: tuple[str, ...] = (
    "robot_side.tasks.obstacle.resolutions:boolean_similarity",
    "robot_side.tasks.obstacle.resolutions:boolean_similarity",
    "robot_side.tasks.obstacle.resolutions:high_similarity",
)
ELABORATION_SIMILARITY = "robot_side.tasks.obstacle.resolutions:high_similarity"
