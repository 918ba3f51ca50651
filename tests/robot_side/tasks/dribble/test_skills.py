"""The ball-handling state machine of fig. 5.3 on a real FieldWorld, and the snapshot."""

import math
import time

import matplotlib.image as mpimg
import numpy as np
import pytest

from robot_side.link.field_geometry import SLOT_CENTRES_RAD, Obstacle, Pose2D
from robot_side.link.task_wire import MAX_SPEED_MPS
from robot_side.tasks.dribble.skills import (
    SEARCH,
    SELECT_ACTION,
    BallHandlingFSM,
    shoot_bearing_rad,
)
from sim_bridge.field.render import render_field
from sim_bridge.field.world import FieldWorld


def test_search_and_approach_reach_the_ball_facing_it():
    # The ball is behind the robot: it must turn to find it, then walk there.
    with FieldWorld(seed=0, robot_pose=Pose2D(0.0, 0.0, 0.0), ball_xy_m=(-1.5, 0.5)) as w:
        fsm = BallHandlingFSM(w)
        assert fsm.state == SEARCH
        dp = fsm.to_decision()
        assert dp is not None and fsm.state == SELECT_ACTION
        assert w.ball_in_reach()
        d, b = dp.perception.ball_relative
        assert abs(b) < math.radians(8.0) and d == pytest.approx(0.2, abs=0.04)
        # Walking ~1.4 m at 10 cm/s plus turning and scanning takes at least 14 s.
        assert dp.time_s >= math.hypot(1.5, 0.5) / MAX_SPEED_MPS - 2.0
        assert dp.time_s == pytest.approx(w.time_s)


def test_dribble_goes_where_the_slot_points():
    with FieldWorld(seed=1, robot_pose=Pose2D(-1.0, 0.0, 0.0), ball_xy_m=(-0.5, 0.0)) as w:
        fsm = BallHandlingFSM(w)
        dp = fsm.to_decision()
        heading = w.truth().robot_pose.theta_rad
        k = fsm.execute("dribble", float(SLOT_CENTRES_RAD[10]))
        assert k.touched and fsm.state == SEARCH
        # +36 deg from the decision heading, within the kick's direction spread (10 deg).
        assert abs(k.direction_rad - heading - math.radians(36.0)) <= math.radians(10.5)
        assert k.distance_m == pytest.approx(1.0, abs=0.26)


def test_lost_ball_in_a_goal_ends_the_search():
    with FieldWorld(seed=2, robot_pose=Pose2D(2.0, 0.0, 0.0), ball_xy_m=(2.3, 0.0)) as w:
        fsm = BallHandlingFSM(w, max_search_s=20.0)
        dp = fsm.to_decision()
        k = fsm.execute("shoot", shoot_bearing_rad(dp.perception))
        assert k.outcome == "scored"
        assert fsm.to_decision() is None


@pytest.mark.parametrize("level", ["none", "heavy"])
def test_a_whole_dribbling_trial_is_fast(level):
    """Fig. 5.4/5.5 done crudely here: a trial of several kicks takes well under a second."""
    t0 = time.perf_counter()
    kicks = 0
    with FieldWorld(seed=3, uncertainty=level, robot_pose=Pose2D(-2.0, 0.5, 0.0), ball_xy_m=(-1.5, 0.0),
                    obstacles=[Obstacle(0.5, 0.0), Obstacle(1.8, 0.6)]) as w:
        fsm = BallHandlingFSM(w)
        while w.time_s < 600.0 and not w.truth().ball_in_opponent_goal:
            dp = fsm.to_decision()
            if dp is None:
                break
            fs = dp.perception.free_space
            gb = shoot_bearing_rad(dp.perception)
            g = fs.distances_m[fs.goal_flags]
            if abs(gb) < math.pi / 2 and g.size and np.all(np.abs(fs.goal_distance_m - g) <= 0.5 * fs.goal_distance_m):
                k = fsm.execute("shoot", gb)
            else:
                k = fsm.execute("dribble", float(SLOT_CENTRES_RAD[1 + int(np.argmax(fs.distances_m[1:-1]))]))
            kicks += 1
            if k.outcome == "out":
                w.clear_events()
                w.place_ball((0.0, 0.0))
    wall = time.perf_counter() - t0
    assert kicks >= 2
    assert wall < 1.0


def test_snapshot_png_shows_the_field(tmp_path):
    with FieldWorld(seed=0, obstacles=[Obstacle(0.0, 1.0)], robot_pose=Pose2D(-2.0, 0.0, 0.3)) as w:
        per = w.perceive()
        trail = [(-2.0, 0.0)]
        w.walk_to(-1.0, 0.0, max_time_s=5.0)
        trail.append((w.truth().robot_pose.x_m, w.truth().robot_pose.y_m))
        out = render_field(w, tmp_path / "f.png", perception=per, trail_xy=trail, destination_xy=(-1.0, 0.0), title="t")
    img = mpimg.imread(out)
    assert img.shape[0] > 300 and img.shape[1] > 400
    rgb = img[..., :3]
    green = (rgb[..., 1] > 0.45) & (rgb[..., 0] < 0.3) & (rgb[..., 2] < 0.3)
    orange = (rgb[..., 0] > 0.9) & (np.abs(rgb[..., 1] - 0.65) < 0.1) & (rgb[..., 2] < 0.1)
    assert green.mean() > 0.3
    assert orange.sum() > 10


def test_unreachable_ball_gives_up_instead_of_looping():
    # The ball is wedged in a gap between two boxes too narrow for the robot.
    boxes = [Obstacle(0.0, 0.2, 1.0, 0.3, "box"), Obstacle(0.0, -0.2, 1.0, 0.3, "box")]
    with FieldWorld(seed=0, robot_pose=Pose2D(-2.0, 0.0, 0.0), ball_xy_m=(0.2, 0.0), obstacles=boxes) as w:
        fsm = BallHandlingFSM(w, max_search_s=10.0)
        t0 = time.perf_counter()
        assert fsm.to_decision() is None
        assert time.perf_counter() - t0 < 1.0
        assert w.truth().collided


def test_approach_steps_round_an_obstacle_in_the_way():
    wall = [Obstacle(-1.0, 0.0, 0.3, 0.6, "box")]
    with FieldWorld(seed=2, uncertainty="low", robot_pose=Pose2D(-2.0, 0.0, 0.0), ball_xy_m=(0.0, 0.0), obstacles=wall) as w:
        dp = BallHandlingFSM(w).to_decision()
        assert dp is not None and w.ball_in_reach()
        # It bumped into the box once on the straight line, then went round.
        assert w.truth().collided
