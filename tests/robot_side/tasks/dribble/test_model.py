"""Figs. 5.4 and 5.5 on hand-built states."""

import math

import numpy as np
import pytest

from robot_side.link.field_geometry import N_SLOTS, Pose2D
from robot_side.link.task_wire import FreeSpace, Perception
from robot_side.tasks.dribble.model import DRIBBLE, SHOOT, DribbleModel
from robot_side.tasks.dribble.state import DribbleState, from_perception, split_vector


def make_state(dists=300.0, goal=(6, 7, 8), goal_dist=300.0, goal_angle=0.0):
    d = np.full(N_SLOTS, float(dists)) if np.isscalar(dists) else np.asarray(dists, dtype=float)
    g = np.zeros(N_SLOTS, dtype=bool)
    g[list(goal)] = True
    return DribbleState(d, g, goal_dist, goal_angle)


def test_clear_goal_slots_shoot():
    assert DribbleModel().select_action(make_state()) == SHOOT


def test_goal_slot_closer_than_gamma_goal_dist_dribbles():
    d = np.full(N_SLOTS, 300.0)
    d[7] = 149.0  # |300 - 149| = 151 > 0.5 * 300
    assert DribbleModel().select_action(make_state(d)) == DRIBBLE
    d[7] = 151.0  # 149 < 150: still clear
    assert DribbleModel().select_action(make_state(d)) == SHOOT


def test_gamma_is_the_threshold():
    d = np.full(N_SLOTS, 300.0)
    d[7] = 100.0  # diff 200: dribble at Gamma 0.5, shoot at Gamma 0.7 (210)
    assert DribbleModel(0.5).select_action(make_state(d)) == DRIBBLE
    assert DribbleModel(0.7).select_action(make_state(d)) == SHOOT


def test_non_goal_slots_do_not_matter_for_shoot():
    d = np.full(N_SLOTS, 300.0)
    d[[0, 1, 2, 12, 13, 14]] = 20.0
    assert DribbleModel().select_action(make_state(d)) == SHOOT


def test_goal_behind_dribbles():
    assert DribbleModel().select_action(make_state(goal_angle=math.pi / 2 + 0.01)) == DRIBBLE
    assert DribbleModel().select_action(make_state(goal_angle=-math.pi / 2 - 0.01)) == DRIBBLE
    assert DribbleModel().select_action(make_state(goal_angle=math.pi / 2 - 0.01)) == SHOOT


def test_no_goal_slot_dribbles():
    assert DribbleModel().select_action(make_state(goal=())) == DRIBBLE


def test_direction_goal_behind_picks_nearer_end_slot():
    m = DribbleModel()
    assert m.select_direction(make_state(goal_angle=2.5)) == N_SLOTS - 1
    assert m.select_direction(make_state(goal_angle=-2.5)) == 0


def test_direction_weighted_maximum():
    d = np.full(N_SLOTS, 100.0)
    d[10] = 300.0
    assert DribbleModel().select_direction(make_state(d)) == 10
    # The neighbours weigh in: a wide gap beats a narrow peak.
    d = np.full(N_SLOTS, 100.0)
    d[3] = 300.0            # 0.25*100 + 0.5*300 + 0.25*100 = 200
    d[[9, 10, 11]] = 250.0  # slot 10: 250
    assert DribbleModel().select_direction(make_state(d)) == 10


def test_direction_ties_go_to_the_rightmost_inner_slot():
    # Strict '>' keeps the first maximum: slot 1, never the end slot 0.
    assert DribbleModel().select_direction(make_state()) == 1


def test_end_slots_never_chosen_with_goal_in_front():
    d = np.full(N_SLOTS, 50.0)
    d[0] = d[14] = 300.0
    assert DribbleModel().select_direction(make_state(d)) in (1, 13)


def test_pi_model():
    assert DribbleModel().pi_model(make_state()) == (SHOOT, None)
    d = np.full(N_SLOTS, 300.0)
    d[7] = 50.0
    assert DribbleModel().pi_model(make_state(d))[0] == DRIBBLE


def test_bad_gamma():
    with pytest.raises(ValueError):
        DribbleModel(1.5)


def test_state_from_perception_in_cm_and_relative_bearing():
    fs = FreeSpace(np.full(N_SLOTS, 1.5), np.arange(N_SLOTS) == 7, 3.0)
    p = Perception(fs, Pose2D(0.0, 0.0, math.pi / 2), None)
    s = from_perception(p)
    assert s.distances_cm[0] == pytest.approx(150.0)
    assert s.goal_distance_cm == pytest.approx(300.0)
    assert s.goal_angle_rad == pytest.approx(-math.pi / 2)
    d, g = split_vector(s.vector())
    assert np.allclose(d, 150.0) and g[7] and g.sum() == 1
