"""The console's decision broadcast layout and command mapping (no pygame, no Zenoh)."""

import math

import numpy as np
import pytest

from robot_side.link import task_wire as tw
from robot_side.link import wire
from robot_side.tasks.console_link import sample_decision


@pytest.mark.parametrize("task,res", [("obstacle", 0), ("obstacle", 1), ("obstacle", 2), ("dribble", 0)])
def test_decision_round_trips_through_the_wire(task, res):
    d = sample_decision(task, resolution=res, decision_seq=123456, episode=7)
    msg = tw.encode_decision(d, sequence=9)
    assert len(msg.sensors) <= wire.MAX_STATE_VALUES and len(msg.action) <= wire.MAX_STATE_VALUES
    back = tw.decode_decision(wire.decode_state(wire.encode_state(msg)))
    assert (back.task, back.decision_seq, back.resolution, back.episode) == (task, 123456, d.resolution, 7)
    assert back.action_code == d.action_code and back.source == d.source and back.skill == d.skill
    fs, fs2 = d.perception.free_space, back.perception.free_space
    np.testing.assert_allclose(fs2.distances_m, fs.distances_m, atol=1e-6)
    np.testing.assert_array_equal(fs2.goal_flags, fs.goal_flags)
    assert fs2.goal_distance_m == pytest.approx(fs.goal_distance_m, abs=1e-5)
    p, p2 = d.perception.believed_pose, back.perception.believed_pose
    assert (p2.x_m, p2.y_m, p2.theta_rad) == pytest.approx((p.x_m, p.y_m, p.theta_rad), abs=1e-6)
    assert back.perception.ball_relative == pytest.approx(d.perception.ball_relative, abs=1e-6)
    np.testing.assert_allclose(back.level_state, d.level_state, atol=1e-6)
    if d.destination_xy_m is None:
        assert back.destination_xy_m is None
    else:
        assert back.destination_xy_m == pytest.approx(d.destination_xy_m, abs=1e-5)
    assert back.direction_rad == pytest.approx(d.direction_rad, abs=1e-6)


def test_a_foreign_layout_is_refused():
    msg = tw.encode_decision(sample_decision("obstacle"), sequence=1)
    bad = wire.RobotState(**{**msg.__dict__, "sensors": (2.0,) + msg.sensors[1:]})
    with pytest.raises(tw.StateLayoutError):
        tw.decode_decision(bad)
    walk = wire.RobotState(1, 0, 5, 3, 0, 0, False, False, sensors=(0.1,) * 7, action=(0.0,) * 4)
    with pytest.raises(tw.StateLayoutError):
        tw.decode_decision(walk)


def test_radio_buttons_follow_thesis_6_1_4():
    assert tw.radio_buttons_enabled("obstacle", tw.LOW) == (0, 2, 4, 6, 8)
    assert tw.radio_buttons_enabled("obstacle", tw.MEDIUM) == tuple(range(9))
    assert tw.radio_buttons_enabled("obstacle", tw.HIGH) == ()
    assert [tw.radio_to_slot(tw.LOW, b) for b in (0, 2, 4, 6, 8)] == [0, 1, 2, 3, 4]
    with pytest.raises(ValueError):
        tw.radio_to_slot(tw.LOW, 3)
    with pytest.raises(ValueError):
        tw.radio_to_slot(tw.HIGH, 4)
    # Each enabled low button points within its low slot.
    for b in (0, 2, 4, 6, 8):
        slot = tw.radio_to_slot(tw.LOW, b)
        assert abs(tw.radio_button_bearing_rad(b) - tw.slot_centres_rad(tw.LOW)[slot]) < math.radians(18)


def test_commands_carry_the_decision_and_the_action():
    d = sample_decision("obstacle", resolution=tw.MEDIUM, decision_seq=41)
    c = tw.correct_direction_command(d, 6, sequence=3, sender_id=77)
    assert (c.command, c.resolution, c.action_code, c.decision_seq) == (wire.TeacherCommandKind.CORRECT, 1, 6, 41)
    assert c.params[0] == pytest.approx(math.radians(40))
    e = tw.elaborate_command(d, sequence=4, sender_id=77)
    assert (e.command, e.resolution, e.decision_seq, e.params) == (wire.TeacherCommandKind.ELABORATE, 1, 41, ())
    with pytest.raises(ValueError):
        tw.correct_point_command(d, 1.0, 0.0, sequence=5, sender_id=77)
    h = sample_decision("obstacle", resolution=tw.HIGH, decision_seq=42)
    p = tw.correct_point_command(h, 1.25, -0.5, sequence=6, sender_id=77)
    assert p.action_code == tw.ACTION_POINT and tw.point_params(p) == pytest.approx((1.25, -0.5))
    k = sample_decision("dribble", decision_seq=43)
    assert tw.dribble_direction_slot(tw.correct_kick_command(k, tw.ACTION_DRIBBLE, 3, sequence=7, sender_id=1)) == 3
    left = tw.correct_kick_command(k, tw.ACTION_DRIBBLE, None, sequence=8, sender_id=1)
    assert tw.dribble_direction_slot(left) is None
    assert tw.correct_kick_command(k, tw.ACTION_SHOOT, 3, sequence=9, sender_id=1).params == ()
    # All of them survive the wire.
    for cmd in (c, e, p):
        back = wire.decode_command(wire.encode_command(cmd))
        assert (back.command, back.resolution, back.action_code, back.decision_seq, back.sender_id) == (
            cmd.command, cmd.resolution, cmd.action_code, cmd.decision_seq, cmd.sender_id)
        assert back.params == pytest.approx(cmd.params, abs=1e-6)


def test_occupancy_shown_is_the_robots_level_state():
    d = sample_decision("obstacle", resolution=tw.LOW)
    occ = tw.occupancy(d)
    assert occ is not None and occ.shape == (5,)
    np.testing.assert_array_equal(occ, d.level_state[:5] > 0.5)
    assert occ[2] and not occ[0]  # the sample's obstacle is straight ahead
    assert tw.occupancy(sample_decision("obstacle", resolution=tw.HIGH)) is None
