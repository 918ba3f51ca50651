"""The walk's policies: state features, the thesis's three policies, fit time."""

import time

import numpy as np
import pytest

from robot_side.endpoints.protocol import STANDARD_GRAVITY_MPS2, v2_accelerometer_counts
from robot_side.mc import load_policy, save_policy
from robot_side.walk.joint_space import SIGNAL_NAMES
from robot_side.walk.policies import (
    LWR_STATE,
    NF_STATE,
    WalkStateBuilder,
    fit_walk_policy,
    policy_space,
    walk_state_matrix,
)
from robot_side.walk.task_space import TASK_SIGNAL_NAMES


def _session(n, seed=0):
    """A 50 Hz session's arrays: phases, smoothed sensors (N, 7), joint and task corrections."""
    rng = np.random.default_rng(seed)
    phases = np.arange(n) % 52
    w = 2 * np.pi * phases / 52
    sensors = np.zeros((n, 7))
    sensors[:, 0] = 0.8 * np.sin(2 * w) + rng.normal(0, 0.8, n)   # AccX m/s^2
    sensors[:, 1] = 1.5 * np.sin(w) + rng.normal(0, 1.0, n)       # AccY
    sensors[:, 2] = -STANDARD_GRAVITY_MPS2 + rng.normal(0, 0.3, n)
    sensors[:, 5:] = rng.normal(0, 0.05, (n, 2))
    counts = v2_accelerometer_counts(sensors[:, :3]).astype(float)
    joint = np.column_stack([-0.01 * counts[:, 0], -0.005 * counts[:, 1], -0.012 * counts[:, 0], -0.004 * counts[:, 1]])
    joint += rng.normal(0, 0.01, joint.shape)
    task = np.column_stack([-0.001 * counts[:, 1], 0.002 * counts[:, 0], np.zeros(n), -0.001 * phases / 52])
    return phases, sensors, counts, joint, task


def test_state_features_agree_between_fitting_and_the_controller():
    phases, sensors, counts, _, _ = _session(500)
    names = ("phase", "AccelerometerX_counts", "AccelerometerY_counts", "AngleX", "AccelerometerZ")
    m = walk_state_matrix(names, phases, sensors)
    build = WalkStateBuilder(names)
    for i in range(0, 500, 37):
        np.testing.assert_array_equal(build(int(phases[i]), sensors[i]), m[i])
    np.testing.assert_array_equal(m[:, 1], counts[:, 0])
    with pytest.raises(ValueError, match="unknown"):
        WalkStateBuilder(["Sonar"])


def test_nf_recovers_the_acc_to_roll_and_pitch_association_from_a_session():
    phases, sensors, counts, joint, _ = _session(30_000)
    t0 = time.perf_counter()
    nf = fit_walk_policy("nf", phases=phases, smoothed=sensors, corrections=joint, cycle_length=52)
    fit_s = time.perf_counter() - t0
    assert fit_s < 10.0
    assert nf.state_names == NF_STATE and nf.action_names == SIGNAL_NAMES and policy_space(nf) == "joint"
    assert nf.n_bins == 256
    for ax, ay in ((0, 0), (4, -6), (-3, 8)):
        c = nf.correction(np.array([ax, ay], dtype=float))
        np.testing.assert_allclose(c, [-0.01 * ax, -0.005 * ay, -0.012 * ax, -0.004 * ay], atol=0.004)


def test_lwr_per_phase_task_space_from_a_session(tmp_path):
    phases, sensors, counts, _, task = _session(30_000)
    t0 = time.perf_counter()
    lwr = fit_walk_policy("lwr", phases=phases, smoothed=sensors, corrections=task, cycle_length=52)
    assert time.perf_counter() - t0 < 10.0
    assert lwr.state_names == LWR_STATE and policy_space(lwr) == "task" and lwr.n_keys == 52
    loaded = load_policy(save_policy(lwr, tmp_path / "lwr.npz", {"sessions": ["synthetic"]}))
    # Phase 13 is a quarter cycle: AccY swings to +1.5 m/s^2 (~10 counts), AccX is near 0.
    q = np.array([13.0, 0.0, 10.0])
    c = loaded.correction(q)
    # The per-phase component (-0.001 t / 52) is recovered exactly: it depends on the key only.
    assert c[3] == pytest.approx(-0.001 * 13 / 52, abs=1e-12)
    assert c[0] == pytest.approx(-0.001 * 10.0, abs=0.002) and c[1] == pytest.approx(0.0, abs=0.002)
    # Another phase answers from its own demonstrations: at phase 39 AccY swings to -10 counts.
    assert loaded.correction(np.array([39.0, 0.0, -10.0]))[0] == pytest.approx(0.010, abs=0.002)
    assert loaded.correction(np.array([52.0, 0.0, 0.0])) is None


def test_linear_and_unknown_methods():
    lin = fit_walk_policy("linear", phases=np.zeros(1), smoothed=np.zeros((1, 7)), corrections=None, cycle_length=52)
    assert policy_space(lin) == "joint" and lin.state_names == ("AngleX", "AngleY")
    with pytest.raises(ValueError, match="method"):
        fit_walk_policy("svm", phases=np.zeros(1), smoothed=np.zeros((1, 7)), corrections=np.zeros((1, 4)), cycle_length=52)
    assert TASK_SIGNAL_NAMES == ("C_x_left", "C_y_left", "C_x_right", "C_y_right")
