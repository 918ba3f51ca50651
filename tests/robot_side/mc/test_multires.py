"""Multi-Resolution M+C: the arbitrator of thesis fig. 3.4 and the training records of fig. 3.3."""

import numpy as np
import pytest

from robot_side.mc import (
    Arbitrator,
    DemonstrationDatabase,
    FunctionModel,
    Resolution,
    policies_from_database,
    record_correct,
    record_elaborate,
)


def _arbitrator(db):
    low_c, low_e = policies_from_database(db, 0, state_names=["x"], action_names=["a"], finest_state_names=["x", "y"],
                                          correction_threshold=0.9, elaboration_threshold=0.9)
    high_c, high_e = policies_from_database(db, 1, state_names=["x", "y"], action_names=["a"],
                                            finest_state_names=["x", "y"], correction_threshold=0.9,
                                            elaboration_threshold=0.9)
    low = Resolution("low", f_state=lambda z: np.asarray(z[:1], dtype=float), f_action=lambda a: float(a[0]) * 10,
                     model=FunctionModel(lambda s: np.array([-1.0])), corrections=low_c, elaborations=low_e)
    high = Resolution("high", f_state=lambda z: np.asarray(z, dtype=float), f_action=lambda a: float(a[0]),
                      model=FunctionModel(lambda s: np.array([s.sum()])), corrections=high_c, elaborations=high_e)
    return Arbitrator([low, high])


def test_correct_elaborate_and_model_as_in_fig_3_4(tmp_path):
    with DemonstrationDatabase(tmp_path / "d") as db:
        record_correct(db, 0, np.array([5.0]), np.array([0.9]), session="s")
        record_elaborate(db, 0, np.array([1.0, 1.0]), session="s")
        record_correct(db, 1, np.array([2.0, -2.0]), np.array([42.0]), session="s")
        arb = _arbitrator(db)
    d = arb.decide([5.0, 0.0])  # a similar correction at the abstract level
    assert d.source == "correction" and d.resolution == 0 and d.action == pytest.approx(9.0) and d.path == (0,)
    assert d.similarity == pytest.approx(1.0)
    d = arb.decide([1.0, 1.05])  # no low correction, a similar elaborate -> the finer level's model
    assert d.source == "model" and d.resolution == 1 and d.path == (0, 1) and d.action == pytest.approx(2.05)
    d = arb.decide([2.0, -2.0])  # low: elaborate? no (far from [1, 1]) -> low model
    assert d.source == "model" and d.resolution == 0 and d.action == pytest.approx(-10.0)


def test_finer_corrections_after_an_elaboration(tmp_path):
    with DemonstrationDatabase(tmp_path / "d") as db:
        record_elaborate(db, 0, np.array([2.0, -2.0]), session="s")
        record_correct(db, 1, np.array([2.0, -2.0]), np.array([42.0]), session="s")
        arb = _arbitrator(db)
    d = arb.decide([2.0, -2.0])
    assert d.source == "correction" and d.resolution == 1 and d.action == pytest.approx(42.0)
    with pytest.raises(ValueError):
        Arbitrator([])


def test_empty_database_runs_the_coarsest_model(tmp_path):
    with DemonstrationDatabase(tmp_path / "d") as db:
        arb = _arbitrator(db)
    d = arb.decide([0.0, 0.0])
    assert d.source == "model" and d.resolution == 0 and d.action == pytest.approx(-10.0)
