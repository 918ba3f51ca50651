"""Safety: joint limits, joint speed per tick, debounced latched fall detection, the crouch."""

import numpy as np
import pytest

from robot_side.nao_model.body import JOINT_INDEX, LOWER_RAD, MAX_VELOCITY_RADPS, UPPER_RAD
from robot_side.safety.limits import CommandLimiter, FallDetector, safe_posture


def test_clamped_to_joint_limits():
    lim = CommandLimiter(max_joint_speed_radps=1000.0, period_s=0.02)
    wild = UPPER_RAD + 1.0
    out = lim.limit(wild, UPPER_RAD.copy())
    assert np.all(out <= UPPER_RAD + 1e-12) and np.all(out >= LOWER_RAD - 1e-12)
    assert out[JOINT_INDEX["RHipYawPitch"]] == out[JOINT_INDEX["LHipYawPitch"]]
    assert lim.clipped_ticks == 1


def test_speed_limited_per_tick_and_capped_by_joint_maximum():
    lim = CommandLimiter(max_joint_speed_radps=5.0, period_s=0.02)
    prev = safe_posture()
    target = prev.copy()
    ls, hr = JOINT_INDEX["LShoulderPitch"], JOINT_INDEX["LHipRoll"]
    target[ls] -= 1.0
    target[hr] += 0.5
    out = lim.limit(target, prev)
    assert out[ls] - prev[ls] == pytest.approx(-5.0 * 0.02)
    # LHipRoll's own maximum (4.16 rad/s) is below the 5 rad/s cap.
    assert out[hr] - prev[hr] == pytest.approx(MAX_VELOCITY_RADPS[hr] * 0.02)
    assert lim.speed_limited_ticks == 1
    # Small steps pass unchanged.
    small = out.copy()
    small[ls] += 0.01
    assert lim.limit(small, out)[ls] == pytest.approx(small[ls])


def test_fall_debounced_and_latched():
    det = FallDetector(fall_angle_rad=0.7, debounce_ticks=3)
    assert not det.update(np.array([0.9, 0.0]), 0)  # one spike
    assert not det.update(np.array([0.0, 0.1]), 1)
    assert not det.update(np.array([0.0, -0.8]), 2)
    assert not det.update(np.array([0.0, -0.8]), 3)
    assert det.update(np.array([0.75, -0.8]), 4)
    assert det.fell_at_tick == 4
    assert det.update(np.array([0.0, 0.0]), 5)  # latched
    det.reset()
    assert not det.fallen


def test_safe_posture_is_a_crouch_within_limits():
    q = safe_posture()
    assert np.all(q >= LOWER_RAD) and np.all(q <= UPPER_RAD)
    assert q[JOINT_INDEX["LKneePitch"]] > 1.0 and q[JOINT_INDEX["RKneePitch"]] > 1.0
