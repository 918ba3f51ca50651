"""Joint-space correction (thesis 4.3.2): signs, ankle compensation (eqs. 4.1, 4.2), every n-th tick."""

import numpy as np
import pytest

from robot_side.nao_model.body import JOINT_INDEX
from robot_side.mc.reuse import EveryNthTick, ReuseContext
from robot_side.walk.controller import space_mapping
from robot_side.walk.joint_space import joint_space_deltas


def test_signals_go_to_hips_and_ankles_compensate():
    a, b, c, d = 0.1, -0.05, 0.03, 0.07
    deltas = joint_space_deltas(np.array([a, b, c, d]))
    expected = {
        "LHipRoll": a, "LAnkleRoll": -a, "LHipPitch": b, "LAnklePitch": -b,
        "RHipRoll": c, "RAnkleRoll": -c, "RHipPitch": d, "RAnklePitch": -d,
    }
    for name, value in expected.items():
        assert deltas[JOINT_INDEX[name]] == pytest.approx(value), name
    others = [i for n, i in JOINT_INDEX.items() if n not in expected]
    assert np.all(deltas[others] == 0.0)


def test_added_to_model_command_every_nth_tick():
    reuse = EveryNthTick(space_mapping("joint"), 3)
    model = np.linspace(-0.5, 0.5, 26)
    signals = np.array([0.1, 0.0, 0.0, 0.0])
    applied_ticks = []
    for tick in range(7):
        result = reuse.reuse(ReuseContext(tick=tick), model, signals)
        command = np.asarray(result.action)
        if result.applied:
            applied_ticks.append(tick)
            assert command[JOINT_INDEX["LHipRoll"]] == pytest.approx(model[JOINT_INDEX["LHipRoll"]] + 0.1)
            assert command[JOINT_INDEX["LAnkleRoll"]] == pytest.approx(model[JOINT_INDEX["LAnkleRoll"]] - 0.1)
        else:
            assert np.array_equal(command, model) and result.correction is None
    assert applied_ticks == [0, 3, 6]


def test_no_correction_leaves_the_model_alone():
    model = np.ones(26)
    result = space_mapping("joint").reuse(ReuseContext(), model, None)
    assert np.array_equal(result.action, model) and not result.applied


def test_wrong_signal_count_rejected():
    with pytest.raises(ValueError):
        joint_space_deltas(np.zeros(3))
