"""Obstacle-avoidance trials on the real FieldWorld (PyBullet DIRECT) and the scripted teacher."""

import math

from robot_side.link.field_geometry import Obstacle, Pose2D
from robot_side.tasks.field_setups import OBSTACLE_CONFIGS
from robot_side.tasks.obstacle.arbitrator import ObstacleDatabases, ObstacleMRMC
from robot_side.tasks.obstacle.behaviour import TrialConfig, run_trial
from sim_bridge.field.world import FieldWorld
from teleop.teachers.obstacle_planner import FieldPlanner
from teleop.teachers.obstacle_teacher import TeacherConfig
from tools.experiments.obstacle import scripted_teacher


def test_high_model_crosses_the_empty_field():
    with FieldWorld(seed=1, uncertainty="none", obstacles=(), robot_pose=Pose2D(-2.5, 0.0, 0.0)) as w:
        r = run_trial(w, ObstacleMRMC("high_m"))
    assert r.outcome == "reached"
    assert r.actions["high_model"] == r.decisions >= 1
    assert math.hypot(r.path_xy_m[-1][0] - 3.0, r.path_xy_m[-1][1]) < 1.6


def test_low_model_walks_into_a_box_it_cannot_see_at_low_resolution():
    # A robot 1.05 m ahead, a little left, fills two of the three finest slots of the middle
    # low slot: their average stays above
    # 120 cm, the low model walks forward 120 cm and touches it.
    box = (Obstacle(-1.3, 0.2, 0.3, 0.3, "robot"),)
    with FieldWorld(seed=1, uncertainty="none", obstacles=box, robot_pose=Pose2D(-2.5, 0.0, 0.0)) as w:
        r = run_trial(w, ObstacleMRMC("low_m"))
        assert r.outcome == "collision" and r.decisions == 1
        assert w.truth().collided


def test_trial_time_limit():
    with FieldWorld(seed=1, uncertainty="none", obstacles=(), robot_pose=Pose2D(-2.5, 0.0, 0.0)) as w:
        r = run_trial(w, ObstacleMRMC("low_m"), config=TrialConfig(time_limit_s=20.0))
    assert r.outcome == "timeout" and r.time_s <= 20.0 + 1e-6


def test_planner_cost_goes_around_obstacles():
    wall = (Obstacle(0.0, 0.0, 0.3, 3.0, "box"),)
    free = FieldPlanner((), inflate_m=0.23, cell_m=0.05)
    blocked = FieldPlanner(wall, inflate_m=0.23, cell_m=0.05)
    assert free.cost_at(2.5, 0.0) == 0.0
    assert abs(free.cost_at(-1.0, 0.0) - 3.1) < 0.15
    assert blocked.cost_at(-1.0, 0.0) > free.cost_at(-1.0, 0.0) + 1.0
    assert not blocked.segment_clear(-1.0, 0.0, 1.0, 0.0, radius_m=0.2)


def test_scripted_teacher_elaborates_on_an_invisible_obstacle_and_training_records_it(tmp_path):
    box = (Obstacle(-1.3, 0.2, 0.3, 0.3, "robot"),)
    teacher = scripted_teacher(TeacherConfig(mistake_rate=0.0), seed=0)
    with ObstacleDatabases(tmp_path) as dbs, \
            FieldWorld(seed=1, uncertainty="none", obstacles=box, robot_pose=Pose2D(-2.5, 0.0, 0.0)) as w:
        c = ObstacleMRMC("mrmc", dbs)
        teacher.watch = w.truth
        r = run_trial(w, c, teacher=teacher, session="t")
        assert teacher.interventions["elaborate"] >= 1
        assert dbs.counts()["elaborate_low"] >= 1
        assert r.outcome == "reached"
        # The same start again without the teacher: the stored elaboration takes the robot
        # past low resolution at the first decision, and it no longer walks into the box.
        w.place_robot(Pose2D(-2.5, 0.0, 0.0))
        w.clear_events()
        r2 = run_trial(w, c)
        assert r2.outcome == "reached"
        assert r2.actions["low_model"] + r2.actions["low_correction"] < r2.decisions


def test_configurations_are_inside_the_field():
    for name, obstacles in OBSTACLE_CONFIGS.items():
        for o in obstacles:
            assert abs(o.x_m) < 3.0 and abs(o.y_m) < 2.0, name
    assert len(OBSTACLE_CONFIGS["config_a"]) == len(OBSTACLE_CONFIGS["config_b"]) == 3
