"""The synthetic standing cycle sways the hips with the ankles compensating."""

import numpy as np
import pytest

from robot_side.nao_model.body import JOINT_INDEX
from robot_side.walk.cycle import standing_cycle


def test_standing_cycle_sways_hips_with_ankle_compensation():
    cycle = standing_cycle(length=52, sway_rad=0.04)
    hr = cycle.commands_rad[:, JOINT_INDEX["LHipRoll"]]
    ar = cycle.commands_rad[:, JOINT_INDEX["LAnkleRoll"]]
    assert cycle.length == 52 and np.ptp(hr) == pytest.approx(0.08, abs=1e-3)
    assert np.allclose(hr + ar, hr[0] + ar[0])
