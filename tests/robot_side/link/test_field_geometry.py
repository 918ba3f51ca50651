"""The field geometry's one angle convention (wrap_angle, [-pi, pi)) and the goal bearings built on it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_side.link.field_geometry import OPPONENT_GOAL_X_M, Pose2D, goal_bearing_rad, wrap_angle

PI = math.pi
ULP_BELOW_PI = math.nextafter(PI, 0.0)


@pytest.mark.parametrize(("angle", "expected"), [
    (0.0, 0.0),
    (PI, -PI),            # the half-open end: +pi is -pi
    (-PI, -PI),
    (3 * PI, -PI),
    (-3 * PI, -PI),
    (2 * PI, 0.0),
    (-2 * PI, 0.0),
    (PI / 2, PI / 2),
    (-PI / 2, -PI / 2),
    (5 * PI / 2, PI / 2),
])
def test_wrap_angle_is_half_open_at_minus_pi(angle, expected):
    got = wrap_angle(angle)
    assert got == pytest.approx(expected, abs=1e-15)
    assert -PI <= got < PI


def test_wrap_angle_rounding_at_the_ends_is_as_documented():
    # Within an ulp of an odd multiple of pi the rounding may land on the other end.
    assert wrap_angle(ULP_BELOW_PI) == -PI
    assert wrap_angle(math.nextafter(-PI, -4.0)) == PI
    # Every result, these included, lies in [-pi, pi].
    near = [math.nextafter(k * PI, d) for k in (-5, -3, -1, 1, 3, 5) for d in (-math.inf, math.inf)]
    assert all(-PI <= wrap_angle(a) <= PI for a in near)


def test_wrap_angle_of_large_angles_keeps_the_direction():
    rng = np.random.default_rng(0)
    for a in rng.uniform(-1e6, 1e6, 200):
        w = wrap_angle(float(a))
        assert -PI <= w <= PI
        # The same direction, within the documented error of about |a| * 2e-16.
        assert math.sin(w) == pytest.approx(math.sin(a), abs=abs(a) * 2e-16 + 1e-15)
        assert math.cos(w) == pytest.approx(math.cos(a), abs=abs(a) * 2e-16 + 1e-15)


def test_wrap_angle_works_on_numpy_values_alike():
    a = np.array([PI, -PI, 3 * PI, 0.25, 7.0])
    assert np.array_equal(wrap_angle(a), np.array([wrap_angle(float(x)) for x in a]))
    assert wrap_angle(np.float64(7.0)) == wrap_angle(7.0)


def test_goal_bearing_faces_the_goal_from_either_side():
    assert goal_bearing_rad(Pose2D(0.0, 0.0, 0.0)) == 0.0
    # Facing away from the goal on the centre line: the goal is at the -pi end.
    assert goal_bearing_rad(Pose2D(0.0, 0.0, PI)) == -PI
    left = goal_bearing_rad(Pose2D(OPPONENT_GOAL_X_M - 1.0, 1.0, 0.0))
    assert left == pytest.approx(-PI / 4)
