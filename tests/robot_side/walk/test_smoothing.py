"""Running mean, window 5 (thesis 4.3)."""

import numpy as np
import pytest

from robot_side.walk.smoothing import RunningMean


def test_trailing_mean_of_last_five():
    rm = RunningMean(2, window=5)
    outs = [rm.update(np.array([float(i), -2.0 * i])) for i in range(12)]
    assert outs[0] == pytest.approx([0.0, 0.0])
    assert outs[1] == pytest.approx([0.5, -1.0])  # warm-up: mean of what there is
    for i in range(4, 12):
        expected = np.mean(np.arange(i - 4, i + 1))
        assert outs[i] == pytest.approx([expected, -2.0 * expected])
    assert rm.filled == 5


def test_rejects_wrong_width():
    with pytest.raises(ValueError):
        RunningMean(7).update(np.zeros(6))
