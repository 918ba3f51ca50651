"""f_state / f_action of the three obstacle-avoidance resolutions and their thresholds (thesis 6.1)."""

import math

import numpy as np
import pytest

from robot_side.link.field_geometry import N_SLOTS, SLOT_CENTRES_RAD, Pose2D
from robot_side.link.task_wire import FreeSpace, Perception
from robot_side.tasks.obstacle import resolutions as R


def _finest(dist_cm, *, goal_angle=0.0, goal_cm=500.0, flags=None):
    return R.make_finest_state(dist_cm, goal_angle_rad=goal_angle, goal_distance_cm=goal_cm, goal_flags=flags)


def test_slot_geometry_low_36_medium_20_degrees():
    assert np.allclose(np.degrees(R.slot_centres_rad(R.LOW)), [-72, -36, 0, 36, 72])
    assert np.allclose(np.degrees(R.slot_centres_rad(R.MEDIUM)), np.arange(-80, 81, 20))
    assert np.allclose(R.slot_centres_rad(R.HIGH), SLOT_CENTRES_RAD)


def test_low_slot_is_the_average_of_its_three_finest_slots_against_120_cm():
    d = np.full(N_SLOTS, 300.0)
    d[6:9] = [110.0, 110.0, 130.0]  # low slot 2 = finest 6, 7, 8: mean 116.7 < 120 -> occupied
    s = R.f_state(R.LOW)(_finest(d, flags=np.zeros(N_SLOTS)))
    assert s.tolist() == [0, 0, 1, 0, 0, 2]
    d[8] = 150.0  # mean 123.3 -> free
    s = R.f_state(R.LOW)(_finest(d, flags=np.zeros(N_SLOTS)))
    assert s[:5].tolist() == [0, 0, 0, 0, 0]


def test_goal_facing_slot_threshold_is_min_120_and_0_7_goal_distance():
    d = np.full(N_SLOTS, 300.0)
    d[6:9] = 100.0  # in front of the goal at 100 cm
    flags = np.zeros(N_SLOTS, dtype=bool)
    flags[7] = True
    # Goal 130 cm away: threshold 0.7 * 130 = 91 -> 100 cm counts as free (it is the goal).
    assert R.f_state(R.LOW)(_finest(d, goal_cm=130.0, flags=flags))[2] == 0
    # Goal 500 cm away: threshold min(120, 350) = 120 -> occupied.
    assert R.f_state(R.LOW)(_finest(d, goal_cm=500.0, flags=flags))[2] == 1
    # Not goal-facing: 120 whatever the goal distance.
    assert R.f_state(R.LOW)(_finest(d, goal_cm=130.0, flags=np.zeros(N_SLOTS)))[2] == 1


def test_medium_slots_use_overlap_weighted_averages():
    d = np.full(N_SLOTS, 300.0)
    d[7] = 0.0  # finest slot 7 = -6..+6 deg, wholly inside medium slot 4 (-10..+10)
    s = R.f_state(R.MEDIUM)(_finest(d, flags=np.zeros(N_SLOTS)))
    # Medium slot 4: 12/20 of its arc reads 0, the rest 300 -> 120 -> not below 120: free.
    assert s[4] == 0
    d[6] = 200.0  # finest 6 covers 4 of medium 4's 20 deg: (4*200 + 12*0 + 4*300)/20 = 100
    s = R.f_state(R.MEDIUM)(_finest(d, flags=np.zeros(N_SLOTS)))
    assert s[4] == 1 and s[:4].sum() == 0 and s[5:9].sum() == 0
    assert s[9] == 4  # goal straight ahead -> goal slot 4


def test_goal_slot_clamps_when_goal_behind():
    assert R.goal_slot(math.radians(150), R.MEDIUM) == 8
    assert R.goal_slot(math.radians(-150), R.MEDIUM) == 0
    assert R.goal_slot(math.radians(-30), R.LOW) == 1


def test_high_state_frees_goal_slots_that_see_the_goal():
    d = np.full(N_SLOTS, 300.0)
    d[7] = 180.0  # the goal frame at 180 cm
    flags = np.zeros(N_SLOTS, dtype=bool)
    flags[7] = True
    s = R.f_state(R.HIGH)(_finest(d, goal_cm=170.0, flags=flags))
    assert s[7] == 300.0
    # An obstacle in front of the goal (< 0.7 x goal distance) stays.
    d[7] = 60.0
    s = R.f_state(R.HIGH)(_finest(d, goal_cm=170.0, flags=flags))
    assert s[7] == 60.0


def test_f_action_and_destination():
    assert np.allclose(R.f_action(R.LOW)(np.array([4.0])), [math.radians(72), 120.0])
    assert np.allclose(R.f_action(R.MEDIUM)(np.array([0.0])), [math.radians(-80), 120.0])
    assert np.allclose(R.f_action(R.HIGH)(np.array([0.3, 250.0])), [0.3, 250.0])
    pose = Pose2D(-2.0, 1.0, math.pi / 2)
    x, y = R.destination(pose, R.f_action(R.LOW)(np.array([2.0])))
    assert x == pytest.approx(-2.0) and y == pytest.approx(2.2)
    back = R.relative_action(pose, x, y)
    assert back == pytest.approx([0.0, 120.0])


def test_finest_state_from_a_perception():
    fs = FreeSpace(distances_m=np.full(N_SLOTS, 2.0), goal_flags=np.zeros(N_SLOTS, dtype=bool), goal_distance_m=4.0)
    z = R.finest_state(Perception(free_space=fs, believed_pose=Pose2D(-1.0, 1.0, 0.0), ball_relative=None))
    assert z.shape == (R.FINEST_DIM,) and len(R.FINEST_STATE_NAMES) == R.FINEST_DIM
    assert np.all(z[:N_SLOTS] == 200.0) and z[2 * N_SLOTS] == 400.0
    assert z[-1] == pytest.approx(math.atan2(-1.0, 4.0))


def test_similarities():
    a = R.f_state(R.LOW)(_finest(np.full(N_SLOTS, 300.0)))
    b = a.copy()
    b[1] = 1.0
    sims = R.boolean_similarity(a, np.stack([a, b, a]))
    assert sims[0] == pytest.approx(1.0, abs=1e-6) and sims[1] < 0.9
    assert np.argmax(sims) == 2  # exact ties go to the latest demonstration
    z = _finest(np.full(N_SLOTS, 300.0))
    z2 = z.copy()
    z2[:5] = 100.0
    sh = R.high_similarity(z, np.stack([z, z2]))
    assert sh[0] == pytest.approx(1.0, abs=1e-6) and sh[1] < 0.5
    # Goal alignment: the same free space shifted with the goal is the same state.
    d = np.full(N_SLOTS, 300.0)
    d[5] = 80.0
    d_shift = np.roll(d, 2)
    s1 = _finest(d, goal_angle=SLOT_CENTRES_RAD[7])
    s2 = _finest(d_shift, goal_angle=SLOT_CENTRES_RAD[9])
    assert R.high_similarity(s1, s2[None, :])[0] > 0.9


def _fig_5_6(cur, demo):
    """Fig. 5.6 transcribed line by line (slot distances in m), as the reference."""
    n = N_SLOTS
    dc, dd = cur[:n] / 100.0, demo[:n] / 100.0
    ga = cur[-1]
    if ga < -math.pi / 2 or ga > math.pi / 2:
        diff = sum(abs(dc[s] - dd[s]) for s in range(n)) / n
    else:
        g1, g2 = R.goal_slot(cur[-1], R.HIGH), R.goal_slot(demo[-1], R.HIGH)
        diff, num = 0.0, 0
        s1, s2 = g1, g2
        while s1 < n and s2 < n:
            diff += abs(dc[s1] - dd[s2])
            num, s1, s2 = num + 1, s1 + 1, s2 + 1
        s1, s2 = g1, g2
        while s1 >= 0 and s2 >= 0:
            diff += abs(dc[s1] - dd[s2])
            num, s1, s2 = num + 1, s1 - 1, s2 - 1
        diff /= num
    return math.exp(-R.SIMILARITY_K * diff ** 2)


def test_high_similarity_matches_fig_5_6_line_by_line():
    rng = np.random.default_rng(3)
    states = [R.make_finest_state(rng.uniform(20, 300, N_SLOTS), goal_angle_rad=float(rng.uniform(-2.5, 2.5)),
                                  goal_distance_cm=300.0) for _ in range(40)]
    demos = np.stack(states[20:])
    for cur in states[:20]:
        got = R.high_similarity(cur, demos)
        want = [_fig_5_6(cur, d) for d in demos]
        assert np.allclose(got, want, atol=1e-8)
