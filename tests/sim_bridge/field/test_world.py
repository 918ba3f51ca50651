"""FieldWorld in real PyBullet DIRECT: geometry, sonar slots, goal flags, motion, kicks."""

import math

import numpy as np
import pybullet as p
import pytest

from robot_side.link.field_geometry import SLOT_CENTRES_RAD, Obstacle, Pose2D, goal_bearing_rad, goal_flags
from robot_side.link.task_wire import MAX_FREE_DISTANCE_M, MAX_SPEED_MPS
from sim_bridge.field.world import (
    GOAL_AREA_DEPTH_M,
    GOAL_AREA_HALF_WIDTH_M,
    GOAL_DEPTH_M,
    ROBOT_RADIUS_M,
    FieldWorld,
    distort_obstacles,
)


def test_goal_posts_leave_a_1_4_m_mouth_at_the_goal_lines():
    with FieldWorld(seed=0, border_walls=False) as w:
        posts = [b for b in w.static_boxes if b.kind == "goal_post"]
        assert len(posts) == 4
        for b in posts:
            assert abs(b.cx) == pytest.approx(3.0)
            assert abs(b.cy) - b.hy == pytest.approx(0.7)
        # Walking into the mouth is free, into a post is not.
        assert not w.in_collision(3.0, 0.0, 0.05)
        assert w.in_collision(3.0, 0.75, 0.05)


def test_world_is_a_context_manager_that_disconnects():
    with FieldWorld(seed=0) as w:
        cid = w.physics_client_id
        assert p.isConnected(physicsClientId=cid)
    assert not p.isConnected(physicsClientId=cid)


def test_obstacle_at_known_bearing_lands_in_its_slot_at_its_distance():
    # Robot heading -36 deg, obstacle straight along +x: it is at bearing +36 deg = slot 10.
    robot = Pose2D(-1.0, 0.0, math.radians(-36.0))
    with FieldWorld(seed=0, robot_pose=robot) as empty:
        baseline = empty.sonar()
    with FieldWorld(seed=0, robot_pose=robot, obstacles=[Obstacle(0.5, 0.0)]) as w:
        d = w.perceive().free_space.distances_m
    assert SLOT_CENTRES_RAD[10] == pytest.approx(math.radians(36.0))
    # The near face is at x = 0.35, 1.35 m from the robot along the slot's centre ray.
    assert d[10] == pytest.approx(1.35, abs=0.005)
    others = np.arange(15) != 10
    np.testing.assert_allclose(d[others], baseline[others], atol=1e-9)
    assert baseline[10] == pytest.approx(MAX_FREE_DISTANCE_M)


def test_goal_slots_see_the_goal_frame_at_about_the_goal_distance():
    with FieldWorld(seed=0, robot_pose=Pose2D(1.5, 0.0, 0.0)) as w:
        per = w.perceive()
    fs = per.free_space
    assert fs.goal_distance_m == pytest.approx(1.5)
    assert fs.distances_m[7] == pytest.approx(1.5 + GOAL_DEPTH_M, abs=1e-6)
    # Fig. 5.4's test on every goal slot: |goalDist - dist| <= 0.5 goalDist on a clear path.
    assert np.all(np.abs(fs.goal_distance_m - fs.distances_m[fs.goal_flags]) <= 0.5 * fs.goal_distance_m)


@pytest.mark.parametrize(
    ("theta_deg", "expected"),
    [(0.0, [6, 7, 8]), (36.0, [3, 4, 5]), (-36.0, [9, 10, 11]), (180.0, [])],
)
def test_goal_flags_point_at_the_goal_mouth(theta_deg, expected):
    pose = Pose2D(0.0, 0.0, math.radians(theta_deg))
    flags = goal_flags(pose)
    assert np.flatnonzero(flags).tolist() == expected
    if expected:
        centre_slot = int(np.argmin(np.abs(SLOT_CENTRES_RAD - goal_bearing_rad(pose))))
        assert flags[centre_slot]


def test_goal_flags_come_from_the_believed_pose():
    with FieldWorld(seed=4, uncertainty="heavy", robot_pose=Pose2D(0.0, 0.0, 0.0)) as w:
        differ = 0
        for _ in range(50):
            per = w.perceive()
            np.testing.assert_array_equal(per.free_space.goal_flags, goal_flags(per.believed_pose))
            assert per.free_space.goal_distance_m == pytest.approx(
                math.hypot(3.0 - per.believed_pose.x_m, per.believed_pose.y_m)
            )
            differ += int(not np.array_equal(per.free_space.goal_flags, goal_flags(w.truth().robot_pose)))
    assert differ > 0


def test_random_obstacles_avoid_robot_ball_goal_areas_and_each_other():
    for seed in range(20):
        with FieldWorld(seed=seed, random_obstacles=4, robot_pose=Pose2D(-2.5, 0, 0), ball_xy_m=(-2.0, 0.0)) as w:
            obs = w.obstacles
            assert len(obs) == 4
            for i, o in enumerate(obs):
                assert abs(o.x_m) < 3.0 and abs(o.y_m) < 2.0
                assert math.hypot(o.x_m + 2.5, o.y_m) >= 0.6
                assert math.hypot(o.x_m + 2.0, o.y_m) >= 0.5
                assert not (abs(o.x_m) > 3.0 - GOAL_AREA_DEPTH_M and abs(o.y_m) < GOAL_AREA_HALF_WIDTH_M)
                for q in obs[i + 1 :]:
                    assert math.hypot(o.x_m - q.x_m, o.y_m - q.y_m) >= 0.5
    with FieldWorld(seed=3, random_obstacles=3) as a, FieldWorld(seed=3, random_obstacles=3) as b:
        assert a.obstacles == b.obstacles
    with FieldWorld(seed=4, random_obstacles=3) as c:
        assert c.obstacles != a.obstacles


def test_distorted_obstacles_move_within_the_bound():
    base = (Obstacle(0.0, 0.0), Obstacle(1.0, 1.0))
    moved = distort_obstacles(base, np.random.default_rng(0), max_shift_m=0.2)
    shifts = [(m.x_m - o.x_m, m.y_m - o.y_m) for m, o in zip(moved, base, strict=True)]
    assert all(0.0 < max(abs(dx), abs(dy)) <= 0.2 for dx, dy in shifts)


@pytest.mark.parametrize("level", ["none", "heavy"])
def test_speed_never_exceeds_the_limit(level):
    with FieldWorld(seed=1, uncertainty=level, robot_pose=Pose2D(-2.0, 0.0, 0.0)) as w:
        w.perceive()
        for _ in range(20):
            w.place_robot(Pose2D(-2.0, 0.0, 0.0))
            r = w.walk_to(-1.0, 0.5, speed_mps=1.0)
            assert r.time_s >= 1.118 / MAX_SPEED_MPS * 0.999 - 1e-9
            assert r.distance_m / r.time_s <= MAX_SPEED_MPS + 1e-9


def test_walk_to_cut_by_max_time_walks_that_long():
    with FieldWorld(seed=1, robot_pose=Pose2D(-2.0, 0.0, 0.0)) as w:
        r = w.walk_to(0.0, 0.0, max_time_s=5.0)
        assert r.time_s == pytest.approx(5.0)
        assert w.truth().robot_pose.x_m == pytest.approx(-1.5)
        assert w.time_s == pytest.approx(5.0)


def test_walk_to_plans_from_the_belief():
    with FieldWorld(seed=2, robot_pose=Pose2D(-2.0, 0.0, 0.0)) as w:
        # Make the robot believe it stands 0.3 m further forward than it does.
        w._belief = Pose2D(-1.7, 0.0, 0.0)
        w.walk_to(-1.0, 0.0)
        assert w.truth().robot_pose.x_m == pytest.approx(-1.3)
        assert w.believed_pose.x_m == pytest.approx(-1.0)


def test_collision_stops_the_robot_at_contact_and_is_sticky():
    with FieldWorld(seed=0, robot_pose=Pose2D(-2.0, 0.0, 0.0), obstacles=[Obstacle(-1.0, 0.0)]) as w:
        r = w.walk_to(0.0, 0.0)
        assert r.collided and not r.completed
        # 0.7 m walked, then the bump.
        assert r.time_s == pytest.approx(0.7 / MAX_SPEED_MPS + 1.0, abs=0.11)
        x = w.truth().robot_pose.x_m
        # Pushing on costs time but gets nowhere (at most one 1 cm path sample further).
        again = w.walk_to(0.0, 0.0)
        assert again.collided and again.distance_m <= 0.0101
        assert again.time_s == pytest.approx(1.0 + again.distance_m / MAX_SPEED_MPS)
        assert not w.in_collision(w.truth().robot_pose.x_m, 0.0)
        assert -1.15 - ROBOT_RADIUS_M - 0.011 <= x <= -1.15 - ROBOT_RADIUS_M
        assert w.truth().collided
        # Walking away afterwards works; the flag stays until cleared.
        assert not w.walk_to(-2.0, 0.0).collided
        assert w.truth().collided
        w.clear_events()
        assert not w.truth().collided


def test_passing_beside_an_obstacle_is_not_a_collision():
    with FieldWorld(seed=0, robot_pose=Pose2D(-2.0, 0.4, 0.0), obstacles=[Obstacle(-1.0, 0.0)]) as w:
        # Clearance from the obstacle's edge (y = 0.15) to the disc edge: 0.4 - 0.15 - 0.15 = 0.1 m.
        r = w.walk_to(0.0, 0.4)
        assert r.completed and not r.collided
        assert not w.truth().collided


def _kick_samples(kind, level, n=150):
    dist, dirs = [], []
    with FieldWorld(seed=7, uncertainty=level, robot_pose=Pose2D(-2.7, 0.0, 0.0)) as w:
        for _ in range(n):
            w.place_robot(Pose2D(-2.7, 0.0, 0.0))
            w.place_ball((-2.5, 0.0))
            k = w.kick(kind)
            assert k.touched and k.outcome == "in_play"
            dist.append(k.distance_m)
            dirs.append(k.direction_rad)
    return np.array(dist), np.array(dirs)


def test_dribble_rolls_about_one_metre_with_spread():
    d, a = _kick_samples("dribble", "none")
    assert d.mean() == pytest.approx(1.0, abs=0.04)
    assert 0.75 - 1e-9 <= d.min() and d.max() <= 1.25 + 1e-9
    assert d.max() - d.min() > 0.35
    assert np.abs(a).max() <= math.radians(10.0) + 1e-9
    assert np.abs(a).max() > math.radians(7.0)
    dh, ah = _kick_samples("dribble", "heavy")
    assert dh.mean() == pytest.approx(1.0, abs=0.06)
    assert dh.max() - dh.min() > d.max() - d.min()
    assert np.abs(ah).max() > math.radians(10.0)
    assert np.abs(ah).max() <= math.radians(10.0) + 0.12 * math.pi / 2 + 1e-9


def test_shoot_is_a_long_kick():
    d, _ = _kick_samples("shoot", "none", n=40)
    assert d.mean() == pytest.approx(4.0, abs=0.2)
    assert d.min() >= 3.2 - 1e-9


def test_kick_needs_the_ball_in_reach():
    with FieldWorld(seed=0, robot_pose=Pose2D(-2.0, 0.0, 0.0), ball_xy_m=(-1.0, 0.0)) as w:
        k = w.kick("dribble")
        assert not k.touched
        assert w.truth().ball_xy_m == (-1.0, 0.0)
        with pytest.raises(ValueError, match="dribble"):
            w.kick("lob")


def test_ball_outcomes_goal_own_goal_out_and_bounce():
    with FieldWorld(seed=0, robot_pose=Pose2D(1.8, 0.0, 0.0), ball_xy_m=(2.0, 0.0)) as w:
        assert w.kick("shoot").outcome == "scored"
        assert w.truth().ball_in_opponent_goal and w.truth().ball_xy_m[0] > 3.0
        w.clear_events()
        w.place_robot(Pose2D(-1.8, 0.0, math.pi))
        w.place_ball((-2.0, 0.0))
        assert w.kick("shoot").outcome == "own_goal"
        assert w.truth().ball_in_own_goal
        w.place_robot(Pose2D(0.0, 1.0, math.pi / 2))
        w.place_ball((0.0, 1.2))
        assert w.kick("shoot").outcome == "out"
        assert w.truth().ball_out and w.truth().ball_xy_m[1] == pytest.approx(2.0)
    # An obstacle in the way sends the ball back: it never ends up beyond it.
    with FieldWorld(seed=0, robot_pose=Pose2D(-0.8, 0.0, 0.0), ball_xy_m=(-0.6, 0.0), obstacles=[Obstacle(0.0, 0.0)]) as w:
        k = w.kick("shoot")
        assert k.outcome == "in_play"
        assert w.truth().ball_xy_m[0] < -0.15


def test_same_seed_same_run_other_seed_other_run():
    def run(seed):
        out = []
        with FieldWorld(seed=seed, uncertainty="heavy", random_obstacles=2, robot_pose=Pose2D(-2.7, 0, 0), ball_xy_m=(-2.5, 0)) as w:
            out.append(w.perceive().free_space.distances_m.tolist())
            out.append(w.kick("dribble").distance_m)
            for _ in range(3):
                w.walk_to(0.0, 1.0, max_time_s=4.0)
                per = w.perceive()
                out.append(per.believed_pose.as_array().tolist())
            out.append(w.truth().robot_pose.as_array().tolist())
        return out

    assert run(11) == run(11)
    assert run(11) != run(12)


def test_drive_clamps_velocity_to_the_limits():
    with FieldWorld(seed=0, robot_pose=Pose2D(-2.0, 0.0, 0.0)) as w:
        r = w.drive(0.5, 0.0, 5.0, 2.0)
        pose = w.truth().robot_pose
        assert r.time_s == pytest.approx(2.0)
        assert pose.x_m == pytest.approx(-2.0 + 2.0 * MAX_SPEED_MPS)
        assert pose.theta_rad == pytest.approx(1.0)  # MAX_TURN_RADPS * 2 s


def test_analytic_clearance_matches_pybullet_bodies():
    """The motion checks use boxes in numpy; the sonar uses PyBullet bodies: same geometry."""
    rng = np.random.default_rng(0)
    with FieldWorld(seed=9, random_obstacles=3, obstacles=[Obstacle(0.0, 1.0, 0.6, 0.2, "box")]) as w:
        cid = w.physics_client_id
        probe_r = 0.01
        shape = p.createCollisionShape(p.GEOM_SPHERE, radius=probe_r, physicsClientId=cid)
        probe = p.createMultiBody(0.0, shape, basePosition=[0, 0, 0.1], physicsClientId=cid)
        plane = 0
        solids = [i for i in range(p.getNumBodies(physicsClientId=cid)) if i not in (plane, probe)]
        pts = np.column_stack([rng.uniform(-3.6, 3.6, 40), rng.uniform(-2.6, 2.6, 40)])
        analytic = w.clearance_m(pts[:, 0], pts[:, 1])
        for (x, y), expected in zip(pts, analytic, strict=True):
            p.resetBasePositionAndOrientation(probe, [x, y, 0.1], [0, 0, 0, 1], physicsClientId=cid)
            d = [
                c[8]
                for b in solids
                for c in p.getClosestPoints(probe, b, distance=10.0, physicsClientId=cid)
            ]
            assert min(d) + probe_r == pytest.approx(max(expected, 0.0), abs=2e-3)


def test_reset_starts_a_new_trial():
    with FieldWorld(seed=0, robot_pose=Pose2D(-2.0, 0.0, 0.0), obstacles=[Obstacle(-1.0, 0.0)]) as w:
        w.walk_to(0.0, 0.0)
        assert w.truth().collided and w.time_s > 0
        w.reset(robot_pose=Pose2D(-2.5, 1.0, 0.0), ball_xy_m=(1.0, 1.0), obstacles=[])
        t = w.truth()
        assert (t.robot_pose, t.ball_xy_m, t.obstacles, t.collided) == (Pose2D(-2.5, 1.0, 0.0), (1.0, 1.0), (), False)
        assert w.time_s == 0.0 and w.last_perception is None
        assert w.walk_to(0.0, 0.0).completed


def test_crossing_the_field_in_decision_segments_is_fast():
    """An obstacle trial: 60 s simulated at 10 cm/s in 2 s segments, perceiving each time."""
    import time

    t0 = time.perf_counter()
    with FieldWorld(seed=5, uncertainty="heavy", random_obstacles=3, robot_pose=Pose2D(-2.7, 0.0, 0.0)) as w:
        while w.time_s < 60.0:
            w.perceive()
            w.walk_to(2.7, 0.0, max_time_s=2.0)
        assert w.time_s == pytest.approx(60.0, abs=2.0)
    assert time.perf_counter() - t0 < 0.5
