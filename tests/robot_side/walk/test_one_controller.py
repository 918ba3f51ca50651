"""One walk controller for the live teacher and the learned policy alike (issue 11): the same
correction gives the same command whoever supplies it; the teacher's every-n-th tick; the start
blend; the teacher overriding the policy; faulty frames, the held posture and revised cycles."""

from __future__ import annotations

import numpy as np
import pytest

from robot_side.endpoints.protocol import STANDARD_GRAVITY_MPS2, SensorFrame
from robot_side.mc.generalisers import LinearCoupling
from robot_side.endpoints.standin import standing_posture
from robot_side.link.vocabulary import JOINT_SIGNAL_NAMES, TASK_SIGNAL_NAMES, signal_names
from robot_side.walk.controller import MCWalkController
from robot_side.walk.cycle import WalkCycle, standing_cycle
from robot_side.walk.playback import blend_in


def _frame(k: int) -> SensorFrame:
    # A little sway, so the smoothed sensors (and a sensor-reading policy) change from tick to tick.
    s = 0.05 * np.sin(0.3 * k)
    return SensorFrame(t_mono_ns=k, accelerometer_mps2=np.array([s, -s, -STANDARD_GRAVITY_MPS2]),
                       gyroscope_radps=np.array([s, s, 0.0]), torso_angle_rad=np.array([s, 0.5 * s]),
                       joint_positions_rad=np.zeros(26), fsr_kg=np.zeros(8))


def _constant_policy(space: str, value: np.ndarray) -> LinearCoupling:
    """A policy whose answer is ``value`` whatever the state (zero gain, offset = value)."""
    return LinearCoupling(state_names=("AngleX",), action_names=signal_names(space), gain=np.zeros((4, 1)),
                          offset=value)


@pytest.mark.parametrize("space, value", [("joint", [0.03, -0.02, 0.01, 0.04]),
                                          ("task", [0.01, -0.005, 0.004, 0.002])])
def test_a_teachers_correction_and_a_policys_give_the_same_command(space, value):
    cycle = standing_cycle()
    value = np.array(value)
    by_policy = MCWalkController(cycle, _constant_policy(space, value), gate="every_nth", every_n_ticks=4,
                                 start_posture_rad=standing_posture(), blend_ticks=6)
    by_teacher = MCWalkController(cycle, teacher_space=space, teacher_every_n_ticks=4,
                                  start_posture_rad=standing_posture(), blend_ticks=6)
    applied = []
    for tick in range(6 + 3 * cycle.length):
        p = by_policy.step(_frame(tick), None, tick)
        t = by_teacher.step(_frame(tick), value, tick)
        np.testing.assert_array_equal(p.command, t.command)
        np.testing.assert_array_equal(p.applied_signals, t.applied_signals)
        assert p.applied == t.applied and p.phase == t.phase
        if t.applied:
            applied.append(tick)
            assert (p.source, t.source) == ("policy", "teacher")
    # Every 4th walking tick after the 6-tick blend, whoever corrects.
    assert applied == list(range(6, 6 + 3 * cycle.length, 4))


def test_the_teachers_correction_lands_on_every_nth_walking_tick_only():
    cycle = standing_cycle()
    ctl = MCWalkController(cycle, teacher_every_n_ticks=5, keep_steps=True)
    c = np.array([0.05, 0.0, 0.0, 0.0])
    for tick in range(23):
        step = ctl.step(_frame(tick), c, tick)
        if tick % 5:
            assert not step.applied and step.gate_open is False
            np.testing.assert_array_equal(step.command, cycle.commands_rad[tick % cycle.length])
            assert not step.applied_signals.any() and not step.joint_deltas.any()
        else:
            assert step.applied and step.gate_open
            np.testing.assert_array_equal(step.applied_signals, c)
    assert [s.applied for s in ctl.steps].count(True) == 5  # ticks 0, 5, 10, 15, 20
    with pytest.raises(ValueError, match="n >= 1"):
        MCWalkController(cycle, teacher_every_n_ticks=0)


def test_the_start_blend_applies_nothing_then_the_cycle_plays_from_its_first_phase():
    cycle = standing_cycle()
    start = standing_posture() + 0.2
    ctl = MCWalkController(cycle, teacher_space="joint", start_posture_rad=start, blend_ticks=8)
    c = np.full(4, 0.05)
    for tick in range(8):
        step = ctl.step(_frame(tick), c, tick)  # a teacher correcting already: the blend ignores it
        assert step.phase == -1 and not step.applied and step.source is None
        np.testing.assert_array_equal(step.command, blend_in(start, cycle.commands_rad[0], tick, 8))
    np.testing.assert_array_equal(step.command, cycle.commands_rad[0])  # the blend ends on wc(0)
    step = ctl.step(_frame(8), c, 8)
    assert step.phase == 0 and step.applied  # walking tick 0: the first n-th tick


def test_the_teacher_overrides_the_policy_and_faulty_frames_get_no_correction():
    cycle = standing_cycle()
    policy = _constant_policy("joint", np.array([0.01, 0.01, 0.01, 0.01]))
    ctl = MCWalkController(cycle, policy, gate="always")
    teacher = np.array([-0.02, 0.0, 0.0, 0.0])
    step = ctl.step(_frame(0), teacher, 0)
    assert step.source == "teacher" and np.array_equal(step.applied_signals, teacher)
    step = ctl.step(_frame(1), None, 1)
    assert step.source == "policy" and np.array_equal(step.applied_signals, np.full(4, 0.01))
    step = ctl.step(_frame(1), teacher, 2, frame_valid=False)  # the last valid frame standing in
    assert step.source is None and not step.applied and step.phase == 2
    np.testing.assert_array_equal(step.command, cycle.commands_rad[2])


def test_the_teachers_gain_and_bound():
    ctl = MCWalkController(standing_cycle(), teacher_space="task", teacher_gain=2.0, teacher_max_abs=0.03)
    step = ctl.step(_frame(0), np.array([0.01, -0.02, 0.0, 0.005]), 0)
    np.testing.assert_array_equal(step.applied_signals, [0.02, -0.03, 0.0, 0.01])
    assert ctl.teacher_signals == TASK_SIGNAL_NAMES


def test_hold_keeps_the_phase_and_revise_cycle_goes_on_from_it():
    cycle = standing_cycle()
    ctl = MCWalkController(cycle)
    for tick in range(7):
        ctl.step(_frame(tick), None, tick)
    crouch = np.zeros(26)
    for tick in range(7, 12):
        step = ctl.hold(_frame(tick), crouch)
        assert step.phase == 7 and not step.applied and np.array_equal(step.command, crouch)
        assert step.applied_signals.shape == (len(JOINT_SIGNAL_NAMES),)
    revised = WalkCycle(cycle.commands_rad + 0.01, cycle.sensor_mean, cycle.sensor_std, cycle.period_s, {})
    ctl.revise_cycle(revised)
    step = ctl.step(_frame(12), None, 12)
    assert step.phase == 7 and ctl.cycle is revised
    np.testing.assert_array_equal(step.command, revised.commands_rad[7])
