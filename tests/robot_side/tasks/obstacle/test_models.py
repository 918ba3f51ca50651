"""The destination algorithms of thesis figs. 6.4, 6.5, 6.6 on hand-built states."""

import math

import numpy as np
import pytest

from robot_side.link.field_geometry import N_SLOTS, SLOT_CENTRES_RAD
from robot_side.tasks.obstacle import resolutions as R
from robot_side.tasks.obstacle.models import HighModel, LowModel, MediumModel


def _low(occ):
    return np.array(list(occ) + [2], dtype=float)


def test_low_model_follows_fig_6_4():
    m = LowModel()
    assert m.pi_model(_low([1, 1, 0, 1, 1]))[0] == 2  # middle free -> forward
    assert m.pi_model(_low([0, 1, 1, 1, 0]))[0] == 0  # middle blocked, slot 0 free -> 0
    assert m.pi_model(_low([1, 0, 1, 0, 0]))[0] == 4  # slot 0 blocked -> 4 (even if 1, 3 free)
    assert m.pi_model(_low([1, 1, 1, 1, 1]))[0] == 4  # everything blocked -> 4


def test_medium_model_follows_fig_6_5():
    m = MediumModel()

    def state(occ, goal):
        return np.array(list(occ) + [goal], dtype=float)

    assert m.pi_model(state([0] * 9, 4))[0] == 4
    # Goal slot 4 blocked, 3 and 5 free at the same distance: "<=" takes the later one.
    assert m.pi_model(state([0, 0, 0, 0, 1, 0, 0, 0, 0], 4))[0] == 5
    assert m.pi_model(state([0, 0, 0, 0, 1, 1, 1, 1, 1], 6))[0] == 3
    assert m.pi_model(state([1] * 9, 4))[0] == 0  # all blocked: the initial closestSlot


def test_high_model_follows_fig_6_6():
    m = HighModel()
    d = np.full(N_SLOTS, 100.0)
    d[10:13] = [200.0, 280.0, 200.0]
    z = R.make_finest_state(d, goal_angle_rad=0.0, goal_distance_cm=400.0)
    a = m.pi_model(R.f_state(R.HIGH)(z))
    assert a[0] == pytest.approx(SLOT_CENTRES_RAD[11])
    assert a[1] == pytest.approx(0.25 * 200 + 0.5 * 280 + 0.25 * 200)
    # The end slots 0 and 14 are never centres of the window.
    d = np.full(N_SLOTS, 50.0)
    d[0] = 300.0
    a = m.pi_model(R.make_finest_state(d, goal_angle_rad=0.0, goal_distance_cm=400.0))
    assert a[0] == pytest.approx(SLOT_CENTRES_RAD[1]) and a[1] == pytest.approx(0.25 * 300 + 0.75 * 50)


def test_high_model_goal_behind_walks_120_towards_the_nearer_end():
    m = HighModel()
    d = np.full(N_SLOTS, 300.0)
    a = m.pi_model(R.make_finest_state(d, goal_angle_rad=math.radians(120), goal_distance_cm=400.0))
    assert a[0] == pytest.approx(SLOT_CENTRES_RAD[-1]) and a[1] == 120.0
    a = m.pi_model(R.make_finest_state(d, goal_angle_rad=math.radians(-170), goal_distance_cm=400.0))
    assert a[0] == pytest.approx(SLOT_CENTRES_RAD[0])


def test_high_model_ties_go_towards_the_goal():
    m = HighModel()
    d = np.full(N_SLOTS, 300.0)
    a = m.pi_model(R.make_finest_state(d, goal_angle_rad=SLOT_CENTRES_RAD[9], goal_distance_cm=400.0))
    assert a[0] == pytest.approx(SLOT_CENTRES_RAD[9]) and a[1] == 300.0
