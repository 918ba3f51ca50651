"""The simulated Nao's sensors (units, signs), standing, determinism and uncertainty."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from robot_side.endpoints.protocol import STANDARD_GRAVITY_MPS2 as G
from sim_bridge.sim_endpoint import SimNaoEndpoint
from sim_bridge.walk_uncertainty import (
    DEFAULT_UNCERTAINTY,
    NO_UNCERTAINTY,
    UncertaintyConfig,
    resolve_uncertainty,
)
from tools.bench.sim import stepping_motion

FRAME_FIELDS = ("accelerometer_mps2", "gyroscope_radps", "torso_angle_rad", "joint_positions_rad", "fsr_kg")


def _hold_and_read(ep: SimNaoEndpoint, rpy: tuple[float, float, float], ticks: int):
    ep.hold_torso((0.0, 0.0, 0.8), rpy)
    still = ep.read_sensors()
    for _ in range(ticks):
        ep.command_joints(ep.initial_joint_positions_rad)
        ep.step_tick()
    return still, ep.read_sensors()


@pytest.mark.parametrize("pitch", [0.3, -0.2])
def test_torso_pitched_forward_reads_accelerometer_and_angle_y(pitch):
    with SimNaoEndpoint() as ep:
        for frame in _hold_and_read(ep, (0.0, pitch, 0.0), ticks=10):
            # NAOqi sign: upright reads (0, 0, -g); leaning forward reads +g sin(pitch) on X.
            expected = G * np.array([math.sin(pitch), 0.0, -math.cos(pitch)])
            assert np.allclose(frame.accelerometer_mps2, expected, atol=0.15)
            assert frame.torso_angle_rad[1] == pytest.approx(pitch, abs=0.01)
            assert frame.torso_angle_rad[0] == pytest.approx(0.0, abs=0.01)
            assert np.allclose(frame.gyroscope_radps, 0.0, atol=0.05)


def test_torso_rolled_reads_accelerometer_and_angle_x():
    roll = 0.25  # right-hand about x: left side up, leaning to the right
    with SimNaoEndpoint() as ep:
        for frame in _hold_and_read(ep, (roll, 0.0, 0.0), ticks=10):
            expected = G * np.array([0.0, -math.sin(roll), -math.cos(roll)])
            assert np.allclose(frame.accelerometer_mps2, expected, atol=0.15)
            assert frame.torso_angle_rad[0] == pytest.approx(roll, abs=0.01)


def test_free_fall_reads_no_acceleration_and_gyroscope_reads_rotation():
    with SimNaoEndpoint() as ep:
        ep.hold_torso((0.0, 0.0, 3.0), (0.0, 0.0, 0.0))
        ep.release_torso()
        import pybullet as p

        # Spin about the torso's y axis (pitching forward) while falling.
        p.resetBaseVelocity(ep.robot_id, (0, 0, 0), (0.0, 1.5, 0.0), physicsClientId=ep.client_id)
        ep.step_tick()
        ep.step_tick()
        frame = ep.read_sensors()
        assert np.linalg.norm(frame.accelerometer_mps2) < 1.0
        assert frame.gyroscope_radps[1] == pytest.approx(1.5, abs=0.1)
        assert frame.torso_angle_rad[1] > 0.03


def test_standing_still_for_3_s_does_not_fall_and_feet_carry_the_weight():
    with SimNaoEndpoint() as ep:
        start = ep.ground_truth().base_position_m
        for _ in range(150):
            ep.command_joints(ep.initial_joint_positions_rad)
            ep.step_tick()
        truth = ep.ground_truth()
        frame = ep.read_sensors()
        assert not truth.fallen
        assert np.linalg.norm(truth.base_position_m[:2] - start[:2]) < 0.01
        assert abs(ep.sim_time_s - 3.0) < 1e-9
        assert frame.fsr_kg.sum() == pytest.approx(5.305, rel=0.05)
        assert frame.fsr_kg[:4].sum() > 1.5 and frame.fsr_kg[4:].sum() > 1.5
        assert np.allclose(frame.accelerometer_mps2, [0.0, 0.0, -G], atol=0.2)


def _run(seed: int, uncertainty, ticks: int = 100):
    frames, truths = [], []
    with SimNaoEndpoint(seed=seed, uncertainty=uncertainty) as ep:
        stand = ep.initial_joint_positions_rad
        for k in range(ticks):
            ep.command_joints(stepping_motion(stand, k))
            ep.step_tick()
            frames.append(ep.read_sensors())
        truths.append(ep.ground_truth())
    return frames, truths


def _same(a, b) -> bool:
    frames_a, truth_a = a
    frames_b, truth_b = b
    for fa, fb in zip(frames_a, frames_b):
        for name in FRAME_FIELDS:
            if not np.array_equal(getattr(fa, name), getattr(fb, name)):
                return False
    return np.array_equal(truth_a[0].base_position_m, truth_b[0].base_position_m)


def test_uncertainty_none_is_bit_identical_whatever_the_seed():
    assert _same(_run(1, "none"), _run(2, "none"))


def test_default_uncertainty_is_seeded():
    a = _run(5, "default", ticks=50)
    assert _same(a, _run(5, "default", ticks=50))
    assert not _same(a, _run(6, "default", ticks=50))


def test_v2_accelerometer_scale():
    with SimNaoEndpoint(accelerometer_scale="v2_counts") as ep:
        frame = ep.read_sensors()
        counts = ep.accelerometer_counts
        assert counts.dtype.kind == "i"
        assert counts[2] == -64  # -1 g on a -128..127 scale for +-2 g
        assert np.allclose(frame.accelerometer_mps2, counts * (2 * G / 128))


def test_pushes_happen_when_enabled():
    pushy = dataclasses.replace(NO_UNCERTAINTY, push_mean_interval_s=0.2, push_impulse_ns=0.5)
    with SimNaoEndpoint(uncertainty=pushy) as ep:
        for _ in range(50):
            ep.command_joints(ep.initial_joint_positions_rad)
            ep.step_tick()
        assert ep.pushes_applied >= 2


def test_uncertainty_levels_and_tables():
    assert NO_UNCERTAINTY.is_deterministic
    assert not DEFAULT_UNCERTAINTY.is_deterministic
    assert resolve_uncertainty("default") is DEFAULT_UNCERTAINTY
    custom = resolve_uncertainty({"level": "default", "push_impulse_ns": 0.0})
    assert custom.push_impulse_ns == 0.0 and custom.motor_strength_std == DEFAULT_UNCERTAINTY.motor_strength_std
    with pytest.raises(ValueError):
        resolve_uncertainty({"level": "none", "bogus": 1.0})
    with pytest.raises(ValueError):
        UncertaintyConfig(accelerometer_noise_std_mps2=-1.0)


def test_reset_starts_a_new_episode_at_the_origin():
    with SimNaoEndpoint() as ep:
        q = ep.initial_joint_positions_rad.copy()
        for _ in range(20):
            ep.command_joints(q)
            ep.step_tick()
        ep.reset(seed=4)
        assert ep.seed == 4 and ep.tick == 0 and ep.sim_time_s == 0.0
        truth = ep.ground_truth()
        assert truth.distance_walked_m == 0.0 and not truth.fallen


def test_bench_reports_rtf_and_step_time():
    from tools.bench.sim import run_bench

    result = run_bench(seconds=0.5, uncertainty="default")
    assert set(result) >= {"rtf", "physics_hz", "step_us_p50"}
    assert result["rtf"] > 0.0 and result["step_us_p50"] > 0.0
    assert result["physics_hz"] == 250 and isinstance(result["physics_hz"], int)


def test_reset_with_a_seed_reproduces_a_fresh_episode():
    def run(ep):
        stand = ep.initial_joint_positions_rad
        out = []
        for k in range(60):
            ep.command_joints(stepping_motion(stand, k))
            ep.step_tick()
            out.append(ep.read_sensors().accelerometer_mps2)
        return np.array(out)

    with SimNaoEndpoint(seed=3, uncertainty="default") as ep:
        fresh = run(ep)
    with SimNaoEndpoint(seed=9, uncertainty="default") as ep:
        other = run(ep)
        ep.reset(3)
        again = run(ep)
    assert np.array_equal(fresh, again)
    assert not np.array_equal(fresh, other)


def _hip_yaw_pitch_after_loading_the_right_leg(torque_nm: float) -> tuple[float, float]:
    import pybullet as p

    from robot_side.nao_model.body import JOINT_INDEX

    with SimNaoEndpoint(seed=0, uncertainty="none") as ep:
        ep.hold_torso((0.0, 0.0, 0.6), (0.0, 0.0, 0.0))
        q = ep.true_joint_positions_rad()
        q[JOINT_INDEX["LHipYawPitch"]] = -0.3
        thigh = ep.link_index["RThigh"]
        axis = np.array([0.0, 0.7071, 0.7071])  # the right HipYawPitch axis
        arm = np.cross(axis, [1.0, 0.0, 0.0])
        arm /= np.linalg.norm(arm)
        force = np.cross(axis, arm) * torque_nm / 0.1
        for tick in range(80):
            ep.command_joints(q)
            if tick >= 40:
                # A force couple about the right HipYawPitch axis: a load on the right leg only.
                pos, _ = ep.link_pose("RThigh")
                for sign in (1.0, -1.0):
                    p.applyExternalForce(ep.robot_id, thigh, tuple(sign * force), tuple(pos + sign * 0.05 * arm),
                                         p.WORLD_FRAME, physicsClientId=ep.client_id)
            ep.step_tick()
        truth = ep.true_joint_positions_rad()
        return float(truth[JOINT_INDEX["LHipYawPitch"]]), float(truth[JOINT_INDEX["RHipYawPitch"]])


def test_hip_yaw_pitch_is_one_motor_a_load_on_the_right_leg_moves_the_left_joint():
    """Only the left joint has a motor and a gear carries it to the right: loading the right
    leg must drag the left joint too (two mirrored motors would leave the left one alone)."""
    left_free, right_free = _hip_yaw_pitch_after_loading_the_right_leg(0.0)
    left_loaded, right_loaded = _hip_yaw_pitch_after_loading_the_right_leg(2.0)
    assert left_free < -0.2, "the motor did not move the joints"
    assert abs(left_free - right_free) < 0.02
    assert abs(left_loaded - right_loaded) < 0.02
    assert abs(left_loaded - left_free) > 0.01
