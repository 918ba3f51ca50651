"""Each generaliser recovers a known function from noisy samples."""

import math

import numpy as np
import pytest

from robot_side.mc import (
    LinearCoupling,
    LocallyWeightedRegression,
    MostSimilarState,
    NormalFitPerBin,
)


def test_normal_fit_bin_means_and_stds():
    rng = np.random.default_rng(0)
    x = rng.integers(-20, 21, 20_000).astype(float)
    truth = lambda v: 0.01 * v + 0.002 * v**2
    y = np.column_stack([truth(x) + rng.normal(0, 0.05, x.size), -truth(x) + rng.normal(0, 0.02, x.size)])
    nf = NormalFitPerBin.fit(x, y, state_names=["x"], action_names=["a", "b"], input_for_output=(0, 0))
    assert nf.n_bins == 256 and nf.means.shape == (2, 256)
    for v in (-20, -7, 0, 13, 20):
        c = nf.correction(np.array([float(v)]))
        assert c[0] == pytest.approx(truth(v), abs=0.012)
        assert c[1] == pytest.approx(-truth(v), abs=0.005)
        b = nf.bin_of(v)
        assert nf.stds[0, b] == pytest.approx(0.05, rel=0.2) and nf.stds[1, b] == pytest.approx(0.02, rel=0.2)
    # Rounding: 3.4 -> bin 3, 3.6 -> bin 4.
    assert nf.bin_of(3.4) == 3 + 128 and nf.bin_of(3.6) == 4 + 128


def test_normal_fit_empty_bins_nearest_or_no_opinion():
    x = np.array([0.0] * 5 + [10.0] * 5)
    y = np.array([1.0] * 5 + [2.0] * 5)
    near = NormalFitPerBin.fit(x, y, state_names=["x"], action_names=["a"], min_points=3)
    assert near.correction(np.array([3.0]))[0] == 1.0  # nearer to bin 0
    assert near.correction(np.array([8.0]))[0] == 2.0
    assert near.correction(np.array([100.0]))[0] == 2.0  # beyond the demonstrated range: edge value
    assert near.correction(np.array([-128.0]))[0] == 1.0
    none = NormalFitPerBin.fit(x, y, state_names=["x"], action_names=["a"], min_points=3, empty="none")
    assert none.correction(np.array([3.0])) is None and none.correction(np.array([10.0]))[0] == 2.0
    sparse = NormalFitPerBin.fit(x, y, state_names=["x"], action_names=["a"], min_points=6)
    assert sparse.correction(np.array([0.0])) is None  # nothing populated at all
    batch = none.correction_batch(np.array([[0.0], [3.0]]))
    assert batch[0, 0] == 1.0 and np.isnan(batch[1, 0])


def test_lwr_recovers_a_smooth_function_per_partition():
    rng = np.random.default_rng(1)
    n = 6000
    key = rng.integers(0, 4, n)
    s = rng.normal(0, 1, (n, 2)) * [3.0, 0.5]
    f = lambda k, a, b: np.sin(a / 3.0) + 2.0 * b + 0.5 * k
    c = (f(key, s[:, 0], s[:, 1]) + rng.normal(0, 0.05, n))[:, None]
    lwr = LocallyWeightedRegression.fit(np.column_stack([key, s]), c, state_names=["k", "a", "b"],
                                        action_names=["c"], key_column=0, n_keys=5, bandwidth=0.1)
    errs = [abs(lwr.correction(np.array([k, a, b]))[0] - f(k, a, b))
            for k, a, b in [(0, 0.0, 0.0), (1, 1.5, 0.2), (2, -2.0, -0.3), (3, 0.5, 0.1)]]
    assert max(errs) < 0.06
    # The partition matters: the same sensors in another key give that key's answer.
    assert lwr.correction(np.array([3, 0.0, 0.0]))[0] - lwr.correction(np.array([0, 0.0, 0.0]))[0] == pytest.approx(1.5, abs=0.15)
    assert lwr.correction(np.array([4, 0.0, 0.0])) is None  # nobody demonstrated key 4
    assert lwr.correction(np.array([7, 0.0, 0.0])) is None  # outside the keys
    assert lwr.points_for_key(4) == 0


def test_lwr_is_eq_4_9_4_10_exactly():
    rng = np.random.default_rng(2)
    s = rng.normal(0, 1, (40, 2)) @ np.array([[2.0, 0.3], [0.0, 0.5]])
    c = rng.normal(0, 1, (40, 3))
    lwr = LocallyWeightedRegression.fit(s, c, state_names=["a", "b"], action_names=["x", "y", "z"])
    q = np.array([0.3, -0.2])
    inv = np.linalg.inv(lwr.covariance)
    d = np.array([math.exp(-math.sqrt((q - si) @ inv @ (q - si))) for si in s])
    np.testing.assert_allclose(lwr.correction(q), d @ c / d.sum(), rtol=1e-9)
    # Far away the shifted kernel still answers (the nearest dominates) instead of 0/0.
    far = lwr.correction(np.array([1e4, 1e4]))
    assert np.all(np.isfinite(far))
    capped = LocallyWeightedRegression.fit(s, c, state_names=["a", "b"], action_names=["x", "y", "z"], max_distance=5.0)
    assert capped.correction(np.array([1e4, 1e4])) is None and capped.correction(q) is not None


def test_most_similar_state_threshold():
    states = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 5.0]])
    actions = np.array([[10.0], [20.0], [30.0]])
    ms = MostSimilarState(states=states, actions=actions, state_names=["a", "b"], action_names=["u"], threshold=0.9)
    assert ms.correction(np.array([0.95, 0.0]))[0] == 20.0 and ms.last_index == 1
    assert ms.last_similarity == pytest.approx(math.exp(-0.05))
    assert ms.correction(np.array([0.5, 2.5])) is None and ms.last_similarity < 0.9
    with pytest.raises(ValueError, match="similarity"):
        MostSimilarState(states=states, actions=actions, state_names=["a", "b"], action_names=["u"],
                         threshold=0.5, similarity="no_such")


def test_linear_coupling():
    lc = LinearCoupling(state_names=["x"], action_names=["a", "b"], gain=[[2.0], [-1.0]], offset=[0.5, 0.0], limit_abs=3.0)
    np.testing.assert_allclose(lc.correction(np.array([1.0])), [2.5, -1.0])
    np.testing.assert_allclose(lc.correction(np.array([10.0])), [3.0, -3.0])
    np.testing.assert_allclose(lc.correction_batch(np.array([[0.0], [1.0]])), [[0.5, 0.0], [2.5, -1.0]])
