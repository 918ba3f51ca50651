"""The walk controller: gates, spaces, the episode protocol, the teacher and the policy through one step."""

import numpy as np
import pytest

from robot_side.endpoints.protocol import STANDARD_GRAVITY_MPS2, SensorFrame
from robot_side.mc import LocallyWeightedRegression, ReuseContext, save_policy
from robot_side.endpoints.standin import standing_posture
from robot_side.walk.controller import (
    MCWalkController,
    load_controller,
    policy_reuse,
    smoothed_sensor_mean,
)
from robot_side.walk.cycle import WalkCycle, standing_cycle
from robot_side.walk.joint_space import JOINT_SPACE_MAP
from robot_side.walk.policies import LWR_STATE, fit_normal_fit, hand_tuned_linear
from robot_side.walk.task_space import TASK_SIGNAL_NAMES, feet_positions


def _frame(acc=(0.0, 0.0, -STANDARD_GRAVITY_MPS2), angle=(0.0, 0.0)):
    return SensorFrame(t_mono_ns=0, accelerometer_mps2=np.array(acc, dtype=float), gyroscope_radps=np.zeros(3),
                       torso_angle_rad=np.array(angle, dtype=float), joint_positions_rad=np.zeros(26), fsr_kg=np.zeros(8))


def _task_policy(offset=(0.01, 0.0, -0.005, 0.0), cycle_length=52):
    rng = np.random.default_rng(0)
    n = 2000
    states = np.column_stack([rng.integers(0, cycle_length, n), rng.normal(0, 20, (n, 2)).round()])
    return LocallyWeightedRegression.fit(states, np.tile(offset, (n, 1)), state_names=LWR_STATE,
                                         action_names=TASK_SIGNAL_NAMES, key_column=0, n_keys=cycle_length)


def test_anomaly_gate_applies_nothing_inside_the_band_and_the_correction_outside():
    cycle = standing_cycle()  # mu: upright gravity, sigma 0.5 for every sensor
    ctl = MCWalkController(cycle, _task_policy(), gate="anomaly", keep_steps=True)
    for tick in range(10):
        step = ctl.step(_frame(acc=(0.4, -0.4, -STANDARD_GRAVITY_MPS2)), None, tick)  # inside mu +- 3 sigma
        assert not step.gate_open and not step.applied and step.correction is None
        np.testing.assert_array_equal(step.command, step.model_action)
        np.testing.assert_array_equal(step.command, cycle.commands_rad[tick])
    outside = _frame(acc=(3.0, 0.0, -STANDARD_GRAVITY_MPS2))  # AccX 6 sigma off
    for tick in range(10, 16):  # the running mean (window 5) needs a few ticks to leave the band
        step = ctl.step(outside, None, tick)
    assert step.gate_open and step.applied
    np.testing.assert_allclose(step.applied_signals, [0.01, 0.0, -0.005, 0.0], atol=1e-12)
    (l0, r0), (l1, r1) = feet_positions(step.model_action), feet_positions(step.command)
    np.testing.assert_allclose(l1 - l0, [0.01, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(r1 - r0, [-0.005, 0.0, 0.0], atol=1e-12)
    # Smoothed AccX: 0.92, 1.44 (inside 0 +- 1.5), then 1.96, 2.48, 3.0, 3.0 (outside).
    assert [s.applied for s in ctl.steps[10:16]] == [False, False, True, True, True, True]


def test_fixed_interval_joint_space_correction_on_every_26th_walking_tick():
    cycle = standing_cycle()
    counts = np.column_stack([np.arange(-128, 128), np.arange(-128, 128)])
    nf = fit_normal_fit(np.repeat(counts, 3, axis=0), np.full((256 * 3, 4), 0.02), min_points=1)
    ctl = MCWalkController(cycle, nf, gate="every_nth", every_n_ticks=26, keep_steps=True,
                           start_posture_rad=standing_posture(), blend_ticks=10)
    for tick in range(10 + 60):
        ctl.command(_frame(), tick)
    applied = [i for i, s in enumerate(ctl.steps) if s.applied]
    assert applied == [10, 36, 62]  # walking ticks 0, 26, 52 after a 10-tick blend
    step = ctl.steps[36]
    assert step.phase == 26
    np.testing.assert_allclose(step.joint_deltas, JOINT_SPACE_MAP @ np.full(4, 0.02), atol=1e-12)
    assert not any(s.applied for s in ctl.steps[:10]) and ctl.steps[0].phase == -1


def test_hand_tuned_linear_reads_the_torso_angle():
    cycle = standing_cycle()
    ctl = MCWalkController(cycle, hand_tuned_linear(), gate="always")
    step = ctl.step(_frame(angle=(0.1, -0.05)), None, 0)  # one reading: the smoothed value is the reading
    np.testing.assert_allclose(step.applied_signals, [0.05, 0.0125, 0.05, 0.0125])
    assert ctl.space == "joint" and step.source == "policy"


def test_model_only_and_a_policy_file(tmp_path):
    cycle = standing_cycle()
    open_loop = load_controller(cycle)
    step = open_loop.step(_frame(acc=(9.0, 9.0, 0.0)), None, 0)
    assert not step.applied and step.correction is None and step.source is None
    path = save_policy(_task_policy(), tmp_path / "lwr.npz", {"method": "lwr"})
    ctl = load_controller(cycle, path)
    assert ctl.space == "task" and ctl.gate == "anomaly"  # the thesis's pairing for case (e)
    for tick in range(4):
        step = ctl.step(_frame(acc=(3.0, 0.0, -9.8)), None, tick)
    assert step.applied and step.phase == 3
    with pytest.raises(ValueError, match="gate"):
        MCWalkController(cycle, hand_tuned_linear(), gate="sometimes")


def test_runs_a_simulated_episode():
    from sim_bridge.episodes import WalkController, run_episode

    cycle = standing_cycle()
    ctl = MCWalkController(cycle, hand_tuned_linear(), gate="every_nth", every_n_ticks=1,
                           start_posture_rad=standing_posture(), blend_ticks=10, keep_steps=True)
    assert isinstance(ctl, WalkController)
    result = run_episode(ctl, seed=1, uncertainty="none", max_seconds=1.0, initial_posture_rad=standing_posture())
    assert result.time_s > 0 and len(ctl.steps) == round(result.time_s / 0.02)
    assert any(s.applied for s in ctl.steps)


def test_the_anomaly_band_follows_the_smoother():
    cycle = standing_cycle()
    mu = np.zeros_like(cycle.sensor_mean)
    mu[:, 0] = np.arange(cycle.length, dtype=float)  # AccX mean ramps with the phase
    ramp = WalkCycle(cycle.commands_rad, mu, np.full_like(mu, 0.1), cycle.period_s, {})
    smoothed = smoothed_sensor_mean(ramp, 5)
    assert smoothed[10, 0] == pytest.approx(8.0)  # mean of 6..10: the smoother's 2-tick lag
    lagged = np.zeros(7)
    lagged[0] = 8.0
    assert not policy_reuse("joint", ramp, gate="anomaly").is_open(ReuseContext(phase=10, sensors=lagged))
    assert policy_reuse("joint", ramp, gate="anomaly", band="raw").is_open(ReuseContext(phase=10, sensors=lagged))
