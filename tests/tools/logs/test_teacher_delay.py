"""The teacher's reaction delay is found by cross-correlation, and corrections are paired with what they answered."""

from __future__ import annotations

import numpy as np
import pytest

from tools.logs.teacher_delay import DelayEstimateError, delay_compensated, estimate_reaction_delay
from tools.logs.walk_log import SENSOR_INDEX, WalkSessionLog


def _session(delay_ticks: int, n: int = 1500, seed: int = 0) -> WalkSessionLog:
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    phase = t % 60
    sensors = np.zeros((n, 7))
    # A slow random sway on AngleX / AccY, the teacher answering it `delay_ticks` later.
    sway = np.convolve(rng.normal(0, 1, n + 50), np.ones(50) / 50, mode="same")[:n]
    sensors[:, SENSOR_INDEX["AngleX"]] = 0.05 * sway
    sensors[:, SENSOR_INDEX["AccelerometerY"]] = -0.5 * sway + rng.normal(0, 0.05, n)
    answer = np.zeros((n, 4))
    answer[delay_ticks:, 0] = -0.02 * sway[: n - delay_ticks]
    answer[delay_ticks:, 2] = -0.01 * sway[: n - delay_ticks]
    answer += rng.normal(0, 0.0002, answer.shape)
    return WalkSessionLog(source="synthetic", tick=t, time_s=t * 0.02, phase=phase, sensors_raw=sensors,
                          sensors_smoothed=sensors, received=answer, intervening=np.ones(n, bool),
                          applied=answer, space="task")


@pytest.mark.parametrize("delay", [0, 12, 25])
def test_the_delay_is_found_where_the_corrections_answer_the_state(delay):
    est = estimate_reaction_delay(_session(delay), max_lag_s=1.0)
    assert abs(est.lag_ticks - delay) <= 1
    assert est.lag_s == pytest.approx(est.lag_ticks * 0.02)
    assert est.explained_by_lag[est.lag_ticks] > 0.8
    if delay:
        assert est.explained_by_lag[0] < est.explained_by_lag[est.lag_ticks] - 0.05


def test_compensated_pairs_each_correction_with_the_earlier_state():
    log = _session(12)
    paired = delay_compensated(log, 12)
    assert len(paired) == len(log) - 12
    assert np.array_equal(paired.sensors_smoothed, log.sensors_smoothed[:-12])
    assert np.array_equal(paired.phase, log.phase[:-12])
    assert np.array_equal(paired.received, log.received[12:])
    assert np.array_equal(paired.tick, log.tick[12:])
    # After pairing, the state explains the corrections without a lag.
    assert estimate_reaction_delay(paired).lag_ticks <= 1
    assert delay_compensated(log, 0) is log


def test_too_few_corrections_are_refused_with_the_reason():
    log = _session(5, n=60)
    with pytest.raises(DelayEstimateError, match="at least"):
        estimate_reaction_delay(log)


def test_fit_pairs_each_session_with_its_own_delay_and_reports_it():
    from tools.fit.correction_policy import compensate_delays

    logs, report = compensate_delays([_session(10, seed=1), _session(20, seed=2)], None, 1.0)
    assert [abs(r["lag_ticks"] - d) <= 1 for r, d in zip(report, (10, 20))] == [True, True]
    assert len(logs[0]) == 1500 - report[0]["lag_ticks"] and len(logs[1]) == 1500 - report[1]["lag_ticks"]
    assert all(r["explained_at_lag"] > r["explained_at_zero"] for r in report)


def test_a_sensor_that_follows_the_correction_is_not_paired_with_that_consequence():
    # The correction answers the sway 15 ticks late; AccY also shows the correction's own
    # consequence 2 ticks after it, strongly. Without a shortest lag the consequence wins.
    rng = np.random.default_rng(3)
    n = 2000
    t = np.arange(n)
    sway = np.convolve(rng.normal(0, 1, n + 50), np.ones(50) / 50, mode="same")[:n]
    answer = np.zeros((n, 4))
    # The hand's own slow wander: in the correction, so in its consequence, not in the sway.
    answer[:, 0] = 0.004 * np.convolve(rng.normal(0, 1, n + 10), np.ones(10) / 10, mode="same")[:n] * 3
    answer[15:, 0] += -0.02 * sway[:-15]
    sensors = np.zeros((n, 7))
    sensors[:, SENSOR_INDEX["AngleX"]] = 0.05 * sway
    sensors[2:, SENSOR_INDEX["AccelerometerY"]] = 400.0 * answer[:-2, 0]
    log = WalkSessionLog(source="synthetic", tick=t, time_s=t * 0.02, phase=t % 60, sensors_raw=sensors,
                         sensors_smoothed=sensors, received=answer, intervening=np.ones(n, bool), applied=answer,
                         space="task")
    assert estimate_reaction_delay(log, max_lag_s=1.0).lag_ticks <= 2  # paired with the consequence
    est = estimate_reaction_delay(log, max_lag_s=1.0, min_lag_s=0.1)
    assert abs(est.lag_ticks - 15) <= 1  # paired with the cause
    with pytest.raises(DelayEstimateError, match="min_lag_s"):
        estimate_reaction_delay(log, max_lag_s=0.1, min_lag_s=0.1)
