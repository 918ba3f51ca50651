"""`mrmc experiment diagnose`: its measures on known signals and toy plants, and a tiny run."""

from __future__ import annotations

import io
import json
from contextlib import redirect_stdout

import numpy as np

from tools.cli import main as mrmc
from tools.experiments.diagnosis import (
    MAX_LAG_TICKS,
    STEP_SIZE,
    TICK_S,
    agreement,
    lag_summary,
    lagged_correlation,
    loop_gain,
    plant_gains,
)


def test_agreement_tells_a_policy_that_copies_the_teacher_from_one_that_opposes_it():
    rng = np.random.default_rng(0)
    teacher = rng.normal(0, 0.01, (500, 2))
    same = agreement(teacher + rng.normal(0, 0.001, teacher.shape), teacher)
    opposite = agreement(-teacher, teacher)
    assert all(s["sign_agreement"] > 0.9 and s["r2"] > 0.9 for s in same)
    assert all(s["sign_agreement"] < 0.1 and s["r"] < -0.99 and s["r2"] < -3 for s in opposite)


def test_a_sensor_that_follows_the_correction_peaks_at_a_positive_lag_and_a_cause_at_a_negative_one():
    rng = np.random.default_rng(1)
    n = 3000
    c = np.convolve(rng.normal(0, 1, n + 20), np.ones(20) / 20, mode="same")[:n]
    consequence = np.zeros(n)
    consequence[7:] = 2.0 * c[:-7]  # the sensor answers the correction 7 ticks later
    cause = np.zeros(n)
    cause[:-12] = -c[12:]  # the correction answers the sensor 12 ticks later
    after = lag_summary(lagged_correlation(c, consequence + rng.normal(0, 0.01, n)))
    before = lag_summary(lagged_correlation(c, cause + rng.normal(0, 0.01, n)))
    assert after["peak_lag_s"] == 7 * TICK_S and after["peak_r"] > 0.9
    assert before["peak_lag_s"] == -12 * TICK_S and before["peak_r"] < -0.9
    assert len(lagged_correlation(c, cause)) == 2 * MAX_LAG_TICKS + 1


def _toy_step_results(gain: np.ndarray, seeds=(1, 2)) -> list[dict]:
    # A toy plant: the mean AccX/AccY over the step window is gain @ C (plus a seed's own offset).
    rows = []
    for axis, k in (("roll", 0), ("pitch", 1)):
        for sign in (1, -1):
            for s in seeds:
                c = np.zeros(2)
                c[k] = sign * STEP_SIZE["joint"]
                rows.append({"key": f"joint:walking:{axis}:{sign}:{s}", "acc": (gain @ c + 0.3 * s).tolist()})
    return rows


def test_the_step_test_recovers_a_toy_plants_gain_and_the_loop_sign_follows_it():
    gain = np.array([[0.5, 8.0], [-3.0, 0.2]])  # dAcc (rows AccX, AccY) / dC (columns roll, pitch)
    plant = plant_gains(_toy_step_results(gain))["joint"]["walking"]
    measured = np.array([plant["roll"]["dAcc_dC"], plant["pitch"]["dAcc_dC"]]).T
    assert np.allclose(measured, gain)
    # A policy whose correction pushes AccY further the way it deviates: positive feedback.
    stabilising = np.zeros((3, 2, 2))
    stabilising[:, 0, 1] = 0.01  # roll += 0.01 per m/s^2 of AccY: dAccY = -3 * 0.01 < 0 around the loop
    feeding = -stabilising
    assert loop_gain(stabilising, measured)["positive_phases"] == 0
    assert loop_gain(feeding, measured)["positive_phases"] == 3


def test_a_tiny_diagnosis_writes_the_report_and_the_plot_and_a_rerun_takes_its_training_from_the_cache(tmp_path):
    out = tmp_path / "diag"
    argv = ["experiment", "diagnose", "--cases", "ac", "--runs", "1", "--max-seconds", "8",
            "--train-minutes", "0.3", "--session-seconds", "9", "--workers", "2", "--out", str(out), "--json"]
    buf = io.StringIO()
    with redirect_stdout(buf):
        rc = mrmc(argv)
    assert rc == 0
    result = json.loads(buf.getvalue())
    cold = json.loads((out / "cache_use.json").read_text())["by_job"]
    assert cold["run_teaching_job"]["hits"] == 0 and cold["run_teaching_job"]["misses"] >= 2
    rerun = io.StringIO()
    with redirect_stdout(rerun):
        assert mrmc(argv) == 0
    warm = json.loads((out / "cache_use.json").read_text())["by_job"]
    assert warm["run_teaching_job"] == {"hits": cold["run_teaching_job"]["misses"], "misses": 0}
    assert warm["run_fit_job"] == {"hits": 1, "misses": 0}
    assert {k: v for k, v in json.loads(rerun.getvalue()).items() if k != "wall_s"} == \
        {k: v for k, v in result.items() if k != "wall_s"}
    robot = result["robots"][0]
    assert robot["validation_seeds"] == [40000]
    assert set(robot["validation"]) == {"a", "c"}
    assert len(robot["agreement"]["c"]["on_policy"]) == 4
    assert robot["data"]["hold_ticks_case_c"] == 26
    assert set(robot["plant"]["joint"]) == {"standing", "walking"}
    assert (out / "robot_0" / "diagnosis.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
