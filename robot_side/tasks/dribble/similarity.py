"""State similarity for correction reuse (thesis 5.6.2, fig. 5.6, eq. 5.1), K = 5.

With the goal in view the two states' slot distances are compared with the slots that point
at the goal centre aligned ("overlapping the goal slots"): walking right from both goal slots
to the end, then left from both goal slots to the other end (so the goal slot pair is counted
on both walks, as the figure's two loops do), and the sum is divided by the number of pairs
compared. Without the goal in view, slot i is compared with slot i (the rightmost slot is
the origin) and the sum divided by N. similarity = exp(-K diff^2).

Units: the figure's K = 5 only makes sense with diff in metres (a mean difference of 14.5 cm
gives exp(-5 x 0.145^2) = 0.9 = tau; in centimetres no two noisy states would ever match), so
the state's centimetres are divided by 100 before the kernel.

The figure tests goalAngle; S itself carries no angle, so "the goal is in view" is read from
S as "some slot is flagged as facing the goal", for both states (a demonstration without a
goal slot has no goal slot to align with).
"""

from __future__ import annotations

import math

import numpy as np

from robot_side.link.field_geometry import N_SLOTS

K = 5.0
CM_PER_M = 100.0


def goal_slot(flags: np.ndarray) -> int | None:
    """getGoalSlot(): the flagged slot pointing at the goal centre (middle of the flagged run)."""
    idx = np.flatnonzero(np.asarray(flags, dtype=bool))
    if idx.size == 0:
        return None
    # Flags come as one contiguous run; its middle slot points at the centre (lower middle
    # of an even run, deterministically).
    return int(idx[(idx.size - 1) // 2])


def slot_difference_m(curr: np.ndarray, demo: np.ndarray) -> float:
    """Fig. 5.6 lines 1-24: diff in metres between two state vectors S."""
    curr = np.asarray(curr, dtype=float)
    demo = np.asarray(demo, dtype=float)
    d_curr, d_demo = curr[:N_SLOTS] / CM_PER_M, demo[:N_SLOTS] / CM_PER_M
    g_curr, g_demo = goal_slot(curr[N_SLOTS:] > 0.5), goal_slot(demo[N_SLOTS:] > 0.5)
    if g_curr is None or g_demo is None:
        return float(np.sum(np.abs(d_curr - d_demo)) / N_SLOTS)
    diff = 0.0
    num = 0
    s1, s2 = g_curr, g_demo
    while s1 < N_SLOTS and s2 < N_SLOTS:
        diff += abs(d_curr[s1] - d_demo[s2])
        num += 1
        s1 += 1
        s2 += 1
    s1, s2 = g_curr, g_demo
    while s1 >= 0 and s2 >= 0:
        diff += abs(d_curr[s1] - d_demo[s2])
        num += 1
        s1 -= 1
        s2 -= 1
    return diff / num


def similarity(curr: np.ndarray, demo: np.ndarray, *, k: float = K) -> float:
    """Eq. 5.1: exp(-K diff^2) in [0, 1]."""
    diff = slot_difference_m(curr, demo)
    return math.exp(-float(k) * diff * diff)


def dribble_similarity(state: np.ndarray, states: np.ndarray, *, k: float = K) -> np.ndarray:
    """The core's similarity signature (``MostSimilarState(similarity="module:function")``):
    f(state (30,), states (N, 30)) -> (N,) similarities."""
    states = np.atleast_2d(np.asarray(states, dtype=float))
    return np.array([similarity(state, s, k=k) for s in states], dtype=float)


# For MostSimilarState(similarity=...): the lazy "module:function" name of the above.
SIMILARITY_NAME = "robot_side.tasks.dribble.similarity:dribble_similarity"
