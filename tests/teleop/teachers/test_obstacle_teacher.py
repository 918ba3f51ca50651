"""The scripted obstacle teacher's judgement (simulated on the truth) and the high-resolution
correction reuse clipped to the free space (thesis 3.5.4 f_reuse), on the real FieldWorld."""

import math

import numpy as np

from robot_side.link.field_geometry import N_SLOTS, Obstacle, Pose2D
from robot_side.tasks.obstacle import resolutions as R
from robot_side.tasks.obstacle.arbitrator import (
    FreeSpaceReuse,
    ObstacleDatabases,
    ObstacleMRMC,
)
from robot_side.tasks.obstacle.models import LowModel, model_for
from teleop.teachers.obstacle_teacher import TeacherConfig
from sim_bridge.field.world import FieldWorld
from tools.experiments.obstacle import field_view, scripted_teacher

# A robot 1.05 m ahead, a little left: the average of the middle low slot stays above 120 cm,
# so the low state shows nothing, and the low model's 120 cm forward walk touches it.
_HIDDEN = (Obstacle(-1.3, 0.2, 0.3, 0.3, "robot"),)


def _teacher_at(world, config=None):
    t = scripted_teacher(config or TeacherConfig(mistake_rate=0.0), seed=0)
    t.watch = world.truth
    perception = world.perceive()
    t.observe(perception)
    return t, R.finest_state(perception)


def test_teacher_corrects_a_low_model_action_that_would_collide():
    with FieldWorld(seed=1, uncertainty="none", obstacles=_HIDDEN, robot_pose=Pose2D(-2.5, 0.0, 0.0)) as w:
        t, finest = _teacher_at(w)
        state = R.f_state(R.LOW)(finest)
        action = LowModel().pi_model(state)
        assert int(action[0]) == 2 and not state[:5].any()
        assert t.progress(R.f_action(R.LOW)(action)) == -t.config.collision_cost_m  # forward collides
        fb = t.review(R.LOW, state, action, R.f_action(R.LOW)(action), can_elaborate=False)
        assert fb is not None and fb.kind == "correct"
        slot = int(fb.action[0])
        assert slot != 2
        # The corrected 36-degree slot direction is clear here and makes progress.
        assert t.progress(R.f_action(R.LOW)(fb.action)) > 0.0
        assert t.interventions["correct"] == 1


def test_teacher_elaborates_instead_where_it_has_seen_too_little_to_correct_a_coarse_state():
    with FieldWorld(seed=1, uncertainty="none", obstacles=_HIDDEN, robot_pose=Pose2D(-2.5, 0.0, 0.0)) as w:
        t, finest = _teacher_at(w)
        state = R.f_state(R.LOW)(finest)
        action = LowModel().pi_model(state)
        fb = t.review(R.LOW, state, action, R.f_action(R.LOW)(action), can_elaborate=True)
        assert fb is not None and fb.kind == "elaborate"


def test_teacher_lets_a_good_model_action_stand_and_replaces_a_bad_reused_correction():
    with FieldWorld(seed=1, uncertainty="none", obstacles=(), robot_pose=Pose2D(-2.5, 0.0, 0.0)) as w:
        t, finest = _teacher_at(w)
        state = R.f_state(R.LOW)(finest)
        forward = LowModel().pi_model(state)
        assert t.review(R.LOW, state, forward, R.f_action(R.LOW)(forward), can_elaborate=False) is None
        # A reused correction (say a wrong button earlier) sends the robot far to the right
        # on an open field: the teacher replaces it, with the model's own forward slot.
        wrong = np.array([0.0])
        fb = t.review(R.LOW, state, wrong, R.f_action(R.LOW)(wrong), can_elaborate=True, reused=True)
        assert fb is not None and fb.kind == "correct" and int(fb.action[0]) == 2


def test_high_corrections_the_teacher_clicks_lie_in_the_seen_free_space():
    box = (Obstacle(-1.6, 0.0, 0.4, 0.8, "box"),)
    with FieldWorld(seed=1, uncertainty="none", obstacles=box, robot_pose=Pose2D(-2.5, 0.0, 0.0)) as w:
        t, finest = _teacher_at(w)
        z = R.high_state(finest)
        cands = t.candidates(R.HIGH)
        assert cands
        for a in cands:
            assert a[1] <= R.free_distance_cm(z, a[0]) - R.REUSE_MARGIN_CM + 1e-9
        # Straight ahead the box is ~0.7 m away: no candidate walks that way beyond it.
        ahead = [a for a in cands if abs(a[0]) < 0.05]
        assert all(a[1] < 70.0 for a in ahead)


def test_reused_high_correction_is_clipped_to_the_current_free_space(tmp_path):
    def state(ahead_cm):
        d = np.full(N_SLOTS, 300.0)
        d[6:9] = ahead_cm
        return R.make_finest_state(d, goal_angle_rad=0.0, goal_distance_cm=450.0, goal_flags=np.zeros(N_SLOTS))

    with ObstacleDatabases(tmp_path) as dbs:
        dbs.record_correct(R.HIGH, R.f_state(R.HIGH)(state(300.0)), np.array([0.0, 250.0]), session="s")
        corr, _ = dbs.policies(R.HIGH)
        assert isinstance(corr, FreeSpaceReuse)
        c = ObstacleMRMC("high_mc", dbs)
        d = c.decide(state(300.0))
        assert d.source == "correction" and np.allclose(d.action, [0.0, 250.0])
        # The same state except that the middle now ends at 250 cm (similar above the
        # threshold): the reused destination stops short of it by the margin.
        d = c.decide(state(250.0))
        assert d.source == "correction"
        assert math.isclose(d.action[1], 250.0 - R.REUSE_MARGIN_CM)
    assert R.clip_to_free_space(R.f_state(R.HIGH)(state(60.0)), np.array([0.0, 250.0])) is None
    assert R.free_distance_cm(R.f_state(R.HIGH)(state(60.0)), math.pi) == 0.0


def test_teacher_simulates_the_walk_from_the_true_heading_not_the_believed_one():
    # Self-position noise only: the believed heading is off, the walk itself is exact. The
    # robot plans the destination from its belief but walks it in its own frame, so it ends
    # where the relative action points from its *true* pose; the teacher must see that.
    from sim_bridge.field.uncertainty_levels import UncertaintyLevel

    pose_noise = UncertaintyLevel("pose_only", 0.0, 0.08, 0.0)
    with FieldWorld(seed=3, uncertainty=pose_noise, obstacles=(), robot_pose=Pose2D(-2.0, 0.0, 0.0)) as w:
        t, _ = _teacher_at(w)
        believed, true = w.last_perception.believed_pose, w.truth().robot_pose
        assert abs(believed.theta_rad - true.theta_rad) > 0.05  # a heading error worth testing
        action = np.array([0.4, 150.0])
        expected = t._end_point(action)
        w.walk_to(*R.destination(believed, action))
        after = w.truth().robot_pose
        assert math.hypot(after.x_m - expected[0], after.y_m - expected[1]) < 0.01
        # The believed field displacement applied to the true position would be off by
        # the heading error times the 1.5 m walk.
        bx, by = R.destination(believed, action)
        wrong = (true.x_m + bx - believed.x_m, true.y_m + by - believed.y_m)
        assert math.hypot(after.x_m - wrong[0], after.y_m - wrong[1]) > 0.05


def _stub_values(teacher, table):
    """Replace the teacher's simulated values: ``table[key]`` per situation, key the level
    action's first element (None: the high-resolution algorithm)."""

    def values(level, action, situations, *, reuse=None):
        key = None if level == R.HIGH and action is None else float(np.asarray(action).reshape(-1)[0])
        return np.asarray(table[key], dtype=float)

    teacher.values = values


def test_coarse_correction_by_default_must_do_about_as_well_as_elaborating():
    t = scripted_teacher(TeacherConfig(mistake_rate=0.0), seed=0)
    state = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0])
    situations = [None] * 10
    # No agreement test by default: slot 3's mean 0.9 is within coarse_slack_m (0.1) of the
    # high-resolution algorithm's 0.95, though forward is better in 8 of the 10 situations.
    _stub_values(t, {2.0: [1.2] * 8 + [-3.0] * 2, 3.0: [0.9] * 10, None: [0.95] * 10})
    assert t._coarse_fix(R.LOW, state, np.array([3.0]), situations)
    _stub_values(t, {2.0: [1.2] * 8 + [-3.0] * 2, 3.0: [0.9] * 10, None: [1.05] * 10})
    assert not t._coarse_fix(R.LOW, state, np.array([3.0]), situations)


def test_a_coarse_correction_where_it_could_elaborate_must_patch_a_systematic_error():
    t = scripted_teacher(TeacherConfig(mistake_rate=0.0, coarse_agreement=0.9, coarse_slack_m=0.0), seed=0)
    state = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0])  # all free, goal ahead: the model goes forward (slot 2)
    situations = [None] * 10
    # Forward is right in 8 of the 10 situations and collides in 2; slot 3 is clear in all
    # and wins the mean (0.9 > 0.36), but is worse than forward wherever forward is right.
    _stub_values(t, {2.0: [1.2] * 8 + [-3.0] * 2, 3.0: [0.9] * 10, None: [0.8] * 10})
    assert not t._coarse_fix(R.LOW, state, np.array([3.0]), situations)
    # Forward collides in 9 of 10: the error is systematic, slot 3 patches it...
    _stub_values(t, {2.0: [-3.0] * 9 + [1.2], 3.0: [0.9] * 10, None: [0.8] * 10})
    assert t._coarse_fix(R.LOW, state, np.array([3.0]), situations)
    # ...unless elaborating (the high-resolution algorithm there) would do better.
    _stub_values(t, {2.0: [-3.0] * 9 + [1.2], 3.0: [0.9] * 10, None: [1.0] * 10})
    assert not t._coarse_fix(R.LOW, state, np.array([3.0]), situations)


# The look-alike test alone: one remembered situation is enough, and the comparison with the
# high-resolution algorithm on the remembered situations never rejects.
_LOOKALIKES_ONLY = TeacherConfig(mistake_rate=0.0, min_situations=1, coarse_slack_m=10.0)


def _coarse_feedback(world, level, *, knows_field, can_elaborate=True):
    t, finest = _teacher_at(world, _LOOKALIKES_ONLY)
    if knows_field:
        t.field_view = field_view(world)
    state = R.f_state(level)(finest)
    action = model_for(level).pi_model(state)
    assert not t.is_good(R.f_action(level)(action))
    return t, state, t.review(level, state, action, R.f_action(level)(action), can_elaborate=can_elaborate)


def test_teacher_elaborates_where_the_coarse_state_also_means_open_field_elsewhere():
    # At the start the hidden robot makes forward collide, and a low correction would fix
    # it here. But "all free, goal ahead" is what the robot sees almost everywhere on this
    # field, up to the goal: there forward is right and the correction is not.
    for level in (R.LOW, R.MEDIUM):
        with FieldWorld(seed=1, uncertainty="none", obstacles=_HIDDEN, robot_pose=Pose2D(-2.5, 0.0, 0.0)) as w:
            _, state, fb = _coarse_feedback(w, level, knows_field=False)
            assert fb is not None and fb.kind == "correct"
        with FieldWorld(seed=1, uncertainty="none", obstacles=_HIDDEN, robot_pose=Pose2D(-2.5, 0.0, 0.0)) as w:
            t, state, fb = _coarse_feedback(w, level, knows_field=True)
            assert not state[:-1].any()
            looks = t.lookalikes(level, state)
            assert len(looks) > 100 and max(tr.robot_pose.x_m for tr, _ in looks) > 2.0
            assert fb is not None and fb.kind == "elaborate"
        # Without a finer resolution (single-resolution M+C) the teacher corrects as before.
        with FieldWorld(seed=1, uncertainty="none", obstacles=_HIDDEN, robot_pose=Pose2D(-2.5, 0.0, 0.0)) as w:
            _, _, fb = _coarse_feedback(w, level, knows_field=True, can_elaborate=False)
            assert fb is not None and fb.kind == "correct"


def test_teacher_still_corrects_a_coarse_state_that_only_occurs_here():
    # A wide box straight ahead: at medium five middle slots are occupied, a state seen only
    # just in front of the box, where the correction (far right, around it) suits them all.
    wall = (Obstacle(-1.9, 0.0, 0.3, 1.2, "box"),)
    with FieldWorld(seed=1, uncertainty="none", obstacles=wall, robot_pose=Pose2D(-2.5, 0.0, 0.0)) as w:
        t, state, fb = _coarse_feedback(w, R.MEDIUM, knows_field=True)
        looks = t.lookalikes(R.MEDIUM, state)
        assert 0 < len(looks) < 20 and all(tr.robot_pose.x_m < -2.0 for tr, _ in looks)
        assert fb is not None and fb.kind == "correct"
        assert t.fits_lookalikes(R.MEDIUM, state, fb.action)


def test_a_walk_into_the_target_area_ends_there_for_the_lookalikes():
    # 3 m straight at the goal from 1.5 m out would leave the teacher's region behind the
    # goal line; the trial ends when the walk enters the target area.
    with FieldWorld(seed=1, uncertainty="none", obstacles=(), robot_pose=Pose2D(1.5, 0.0, 0.0)) as w:
        t, _ = _teacher_at(w)
        walk = np.array([0.0, 300.0])
        assert t.progress(walk) == -t.config.collision_cost_m
        assert math.isclose(t.progress(walk, ends_in_target=True), t.planner(()).cost_at(1.5, 0.0), abs_tol=1e-6)
