"""MRM+C training (fig. 3.3) and autonomous execution order (fig. 3.4) for obstacle avoidance."""

import math

import numpy as np
import pytest

from robot_side.mc import DemonstrationDatabase
from robot_side.link.field_geometry import N_SLOTS
from robot_side.link.task_wire import ObstacleFeedback as Feedback
from robot_side.tasks.obstacle import resolutions as R
from robot_side.tasks.obstacle.arbitrator import (
    DB_FILES,
    ELABORATION_FILE,
    ObstacleDatabases,
    ObstacleMRMC,
    ReplayTeacher,
)


def _blocked_ahead():
    d = np.full(N_SLOTS, 300.0)
    d[6:9] = 80.0
    return R.make_finest_state(d, goal_angle_rad=0.0, goal_distance_cm=450.0, goal_flags=np.zeros(N_SLOTS))


def _open_field():
    return R.make_finest_state(np.full(N_SLOTS, 300.0), goal_angle_rad=0.0, goal_distance_cm=450.0,
                               goal_flags=np.zeros(N_SLOTS))


def test_elaborate_stores_the_finest_state_and_correct_stores_the_level_state(tmp_path):
    z = _blocked_ahead()
    with ObstacleDatabases(tmp_path) as dbs:
        c = ObstacleMRMC("mrmc", dbs)
        teacher = ReplayTeacher([Feedback("elaborate"), Feedback("correct", np.array([6.0]))])
        d = c.train_decision(z, teacher, session="s1")
        # Low model proposed slot 0 (middle blocked), the teacher elaborated, medium's model was
        # corrected to medium slot 6.
        assert [lv for lv, _ in teacher.shown] == [R.LOW, R.MEDIUM]
        assert teacher.shown[0][1][0] == 0
        assert d.resolution == R.MEDIUM and d.source == "correction" and d.path == (R.LOW, R.MEDIUM)
        assert d.action == pytest.approx(R.f_action(R.MEDIUM)(np.array([6.0])))
    # Read back from the files: the elaboration in the finest representation, given at low;
    # the correction in the medium database with the medium state.
    elab = DemonstrationDatabase.load(tmp_path / ELABORATION_FILE).query()
    assert len(elab) == 1 and elab.kind[0] == "elaborate" and elab.resolution[0] == R.LOW
    assert np.allclose(elab.states[0], z)
    med = DemonstrationDatabase.load(tmp_path / DB_FILES[R.MEDIUM]).query()
    assert len(med) == 1 and med.kind[0] == "correct" and med.resolution[0] == R.MEDIUM
    assert np.allclose(med.states[0], R.f_state(R.MEDIUM)(z)) and med.actions[0, 0] == 6.0
    assert len(DemonstrationDatabase.load(tmp_path / DB_FILES[R.LOW])) == 0


def test_elaborate_at_highest_resolution_is_ignored_and_correct_at_high(tmp_path):
    z = _blocked_ahead()
    with ObstacleDatabases(tmp_path) as dbs:
        c = ObstacleMRMC("mrmc", dbs)
        t = ReplayTeacher([Feedback("elaborate"), Feedback("elaborate"), Feedback("elaborate"),
                           Feedback("correct", np.array([0.5, 150.0]))])
        d = c.train_decision(z, t, session="s")
        # At high there is nothing finer: fig. 3.3 line 8 -- the elaborate is not stored and
        # the model's action stands.
        assert d.resolution == R.HIGH and d.source == "model"
        assert dbs.counts()["elaborate_low"] == 1 and dbs.counts()["elaborate_medium"] == 1
        assert dbs.counts()["elaborate_high"] == 0 and dbs.counts()["correct_high"] == 0


def test_execution_order_of_fig_3_4(tmp_path):
    z_blocked, z_open = _blocked_ahead(), _open_field()
    with ObstacleDatabases(tmp_path) as dbs:
        # Nothing recorded: the low model acts.
        d = ObstacleMRMC("mrmc", dbs).decide(z_blocked)
        assert (d.resolution, d.source, d.path) == (R.LOW, "model", (R.LOW,))
        # An elaboration at low in this state: execution goes to medium and its model acts.
        dbs.record_elaborate(R.LOW, z_blocked, session="s")
        d = ObstacleMRMC("mrmc", dbs).decide(z_blocked)
        assert (d.resolution, d.source, d.path) == (R.MEDIUM, "model", (R.LOW, R.MEDIUM))
        # ...but not in a state unlike it.
        assert ObstacleMRMC("mrmc", dbs).decide(z_open).resolution == R.LOW
        # A correction at low for this state is searched FIRST and wins over the elaboration.
        dbs.record_correct(R.LOW, R.f_state(R.LOW)(z_blocked), np.array([3.0]), session="s")
        d = ObstacleMRMC("mrmc", dbs).decide(z_blocked)
        assert (d.resolution, d.source) == (R.LOW, "correction")
        assert d.action == pytest.approx([math.radians(36), 120.0])
        # MRTE keeps the elaborations but ignores corrections; single-resolution M+C uses them.
        d = ObstacleMRMC("mrte", dbs).decide(z_blocked)
        assert (d.resolution, d.source) == (R.MEDIUM, "model")
        assert ObstacleMRMC("low_mc", dbs).decide(z_blocked).source == "correction"
        assert ObstacleMRMC("low_m", dbs).decide(z_blocked).source == "model"
        assert ObstacleMRMC("high_m").decide(z_blocked).resolution == R.HIGH


def test_unknown_mode_is_refused():
    with pytest.raises(ValueError, match="mode"):
        ObstacleMRMC("ultra")
