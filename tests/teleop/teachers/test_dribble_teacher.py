"""The scripted dribbling teacher on hand-built ground truth, and the behaviour it teaches on the real field world."""

import math

import numpy as np
import pytest

from robot_side.link.field_geometry import N_SLOTS, FieldTruth, Obstacle, Pose2D
from robot_side.tasks.dribble.behaviour import (
    FAILURE_KINDS,
    SCORED,
    apply_feedback,
    run_episode,
)
from robot_side.tasks.dribble.correction import (
    LEVEL_ACTION,
    LEVEL_DIRECTION,
    DribbleCorrections,
)
from robot_side.tasks.dribble.model import DRIBBLE, SHOOT
from robot_side.tasks.dribble.reuse import DribbleDecision, DribbleMC
from robot_side.tasks.dribble.state import DribbleState
from robot_side.link.task_wire import DribbleFeedback as Feedback
from teleop.teachers.dribble_teacher import ScriptedDribbleTeacher, TeacherConfig


def truth(ball=(0.0, 0.0), heading=0.0, obstacles=()):
    robot = Pose2D(ball[0] - 0.2 * math.cos(heading), ball[1] - 0.2 * math.sin(heading), heading)
    return FieldTruth(robot, ball, tuple(obstacles), False, False, False, False)


def decision(action, direction=None, model_direction=7):
    return DribbleDecision(action, direction, "model", None if direction is None else "model", action, model_direction)


def test_open_shot_wanted_and_model_dribble_corrected():
    t = ScriptedDribbleTeacher()
    tr = truth()
    assert t.wanted(tr)[0] == SHOOT
    fb = t.correction(tr, decision(DRIBBLE, 7))
    assert fb == Feedback("action", SHOOT)
    assert t.correction(tr, decision(SHOOT)) is None


def test_blocked_shot_wants_dribble_round_the_blocker():
    t = ScriptedDribbleTeacher()
    tr = truth(obstacles=[Obstacle(1.0, 0.0)])
    wanted, ratings = t.wanted(tr)
    assert wanted == DRIBBLE
    assert not np.isfinite(ratings[7])          # straight into the blocker: not allowed
    best = t.best_direction(ratings)
    assert best != 7 and np.isfinite(ratings[best])
    fb = t.correction(tr, decision(SHOOT, model_direction=7))
    assert fb.level == "action" and fb.action == DRIBBLE and fb.direction == best
    # A model direction the teacher accepts is left to the model.
    fb = t.correction(tr, decision(SHOOT, model_direction=best))
    assert fb == Feedback("action", DRIBBLE, None)
    # A right Dribble in a bad direction is corrected at the second level.
    fb = t.correction(tr, decision(DRIBBLE, 7, model_direction=7))
    assert fb.level == "direction" and fb.direction == best


def test_far_from_goal_no_shot():
    t = ScriptedDribbleTeacher(TeacherConfig(shot_range_m=3.5))
    assert t.wanted(truth(ball=(-1.0, 0.0)))[0] == DRIBBLE
    assert t.wanted(truth(ball=(-0.4, 0.0)))[0] == SHOOT


def test_symmetric_tie_goes_left():
    t = ScriptedDribbleTeacher()
    tr = truth(obstacles=[Obstacle(1.0, 0.0), Obstacle(2.0, 0.8), Obstacle(2.0, -0.8)])
    best = t.best_direction(t.wanted(tr)[1])
    assert best > N_SLOTS // 2


def test_mistakes():
    tr = truth()
    always_wrong = ScriptedDribbleTeacher(TeacherConfig(mistake_rate=1.0, spurious_rate=0.0), seed=1)
    outs = [always_wrong.correction(tr, decision(DRIBBLE, 7)) for _ in range(40)]
    assert any(o is None for o in outs) and all(o is None or o.mistake for o in outs)
    assert all(o is None or o != Feedback("action", SHOOT) for o in outs)
    spurious = ScriptedDribbleTeacher(TeacherConfig(mistake_rate=0.0, spurious_rate=1.0), seed=1)
    fb = spurious.correction(tr, decision(SHOOT))
    assert fb is not None and fb.mistake and fb.action == DRIBBLE
    with pytest.raises(ValueError):
        TeacherConfig(mistake_rate=1.5)


def _state():
    d = np.full(N_SLOTS, 300.0)
    g = np.zeros(N_SLOTS, dtype=bool)
    g[7] = True
    return DribbleState(d, g, 300.0, 0.0)


def test_feedback_is_stored_at_its_level(tmp_path):
    with DribbleCorrections.open(tmp_path / "d.demo") as c:
        mc = DribbleMC(corrections=c)
        s = _state()
        d = mc.decide(s)
        assert d.action == SHOOT
        out = apply_feedback(d, Feedback("action", DRIBBLE, 11), s, mc, c, tick=0, t_ns=0)
        assert (out.action, out.direction, out.action_source) == (DRIBBLE, 11, "correction")
        assert c.counts() == {"action": 1, "direction": 0}
        # The reused first-level direction is corrected: stored at the first level, so it competes.
        d = mc.decide(s)
        assert d.direction == 11 and d.direction_from_action_level
        out = apply_feedback(d, Feedback("direction", DRIBBLE, 3), s, mc, c, tick=1, t_ns=0)
        assert out.direction == 3 and c.counts() == {"action": 2, "direction": 0}
        # A model direction corrected goes to the second level.
        d2 = DribbleDecision(DRIBBLE, 1, "model", "model", DRIBBLE, 1)
        apply_feedback(d2, Feedback("direction", DRIBBLE, 12), s, mc, c, tick=2, t_ns=0)
        assert c.count(LEVEL_DIRECTION) == 1 and c.count(LEVEL_ACTION) == 2


def test_episode_on_the_field_world(tmp_path):
    from sim_bridge.field.world import FieldWorld

    obstacles = (Obstacle(0.4, 0.0), Obstacle(1.4, 0.8), Obstacle(1.4, -0.8))
    with DribbleCorrections.open(tmp_path / "d.demo") as c:
        teacher = ScriptedDribbleTeacher(seed=0)
        mc = DribbleMC(corrections=c)
        total = 0
        for seed in range(2):
            with FieldWorld(seed=seed, uncertainty="low", obstacles=obstacles, robot_pose=Pose2D(-2.0, 0.0, 0.0),
                            ball_xy_m=(-0.4, 0.0)) as w:
                teacher.watch = w.truth
                r = run_episode(w, mc, teacher=teacher, corrections=c, timeout_s=300.0)
            assert r.outcome in (SCORED,) + FAILURE_KINDS
            assert r.decisions and r.time_s > 0
            assert r.decisions[0].ball_before_xy_m == pytest.approx((-0.4, 0.0))
            total += r.corrections
        # The blocked start makes the teacher correct at least once; every correction is stored.
        assert total >= 1 and sum(c.counts().values()) == total


def test_review_judges_the_field_the_teacher_watches():
    seen = [truth(), truth(obstacles=[Obstacle(1.0, 0.0)])]
    t = ScriptedDribbleTeacher(watch=lambda: seen[0])
    # Open shot in view: a Dribble is corrected to Shoot; with the blocker in view, a Shoot to Dribble.
    assert t.review(decision(DRIBBLE, 7)) == Feedback("action", SHOOT)
    seen.pop(0)
    fb = t.review(decision(SHOOT, model_direction=7))
    assert fb.action == DRIBBLE and fb.direction != 7


def test_review_without_a_view_of_the_field_says_so():
    with pytest.raises(RuntimeError, match="no view of the field"):
        ScriptedDribbleTeacher().review(decision(SHOOT))
