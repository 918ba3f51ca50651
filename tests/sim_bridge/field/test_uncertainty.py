"""The uncertainty levels of thesis 7.3: names, magnitudes and their effect in the world."""

import dataclasses
import math

import numpy as np
import pytest

from robot_side.link.field_geometry import Obstacle, Pose2D
from sim_bridge.field.uncertainty_levels import (
    UNCERTAINTY_LEVEL_NAMES,
    UNCERTAINTY_LEVELS,
    noisy_displacement,
    noisy_free_space,
    noisy_pose,
    uncertainty_level,
)
from sim_bridge.field.world import FieldWorld

THESIS_7_3 = {
    "none": (0.00, 0.00, 0.00),
    "low": (0.10, 0.02, 0.03),
    "medium": (0.20, 0.04, 0.06),
    "moderate": (0.30, 0.06, 0.09),
    "heavy": (0.40, 0.08, 0.12),
}


def test_levels_are_the_thesis_table():
    assert UNCERTAINTY_LEVEL_NAMES == ("none", "low", "medium", "moderate", "heavy")
    assert tuple(UNCERTAINTY_LEVELS) == UNCERTAINTY_LEVEL_NAMES
    for name, (f, s, m) in THESIS_7_3.items():
        lv = uncertainty_level(name)
        assert (lv.name, lv.free_space_noise, lv.self_position_noise, lv.motion_noise) == (name, f, s, m)
    with pytest.raises(dataclasses.FrozenInstanceError):
        UNCERTAINTY_LEVELS["low"].motion_noise = 0.5  # type: ignore[misc]
    with pytest.raises(ValueError, match="moderate"):
        uncertainty_level("extreme")


def _assert_uniform(samples, half_width):
    """Uniform on [-h, h]: reaches both ends, mean 0, std h/sqrt(3)."""
    samples = np.asarray(samples)
    assert np.abs(samples).max() <= half_width + 1e-12
    assert np.abs(samples).max() > 0.97 * half_width
    assert samples.mean() == pytest.approx(0.0, abs=0.05 * half_width)
    assert samples.std() == pytest.approx(half_width / math.sqrt(3), rel=0.06)


@pytest.mark.parametrize("name", ["low", "medium", "moderate", "heavy"])
def test_free_space_noise_is_relative_and_uniform(name):
    lv = uncertainty_level(name)
    rng = np.random.default_rng(0)
    true = np.full(15, 1.0)
    rel = np.concatenate([noisy_free_space(true, lv, rng) - 1.0 for _ in range(200)])
    _assert_uniform(rel, lv.free_space_noise)


@pytest.mark.parametrize("name", ["low", "heavy"])
def test_self_position_noise_is_a_fraction_of_each_half_range(name):
    lv = uncertainty_level(name)
    rng = np.random.default_rng(1)
    truth = Pose2D(0.5, -0.5, 0.2)
    e = np.array([noisy_pose(truth, lv, rng).as_array() - truth.as_array() for _ in range(3000)])
    _assert_uniform(e[:, 0], lv.self_position_noise * 3.0)
    _assert_uniform(e[:, 1], lv.self_position_noise * 2.0)
    _assert_uniform(e[:, 2], lv.self_position_noise * math.pi)


@pytest.mark.parametrize("name", ["low", "heavy"])
def test_motion_noise_is_relative_to_the_commanded_motion(name):
    lv = uncertainty_level(name)
    rng = np.random.default_rng(2)
    ex = np.array([noisy_displacement(1.0, 0.0, 0.5, lv, rng) for _ in range(3000)])
    _assert_uniform(ex[:, 0] - 1.0, lv.motion_noise)
    _assert_uniform(ex[:, 1], lv.motion_noise)
    _assert_uniform((ex[:, 2] - 0.5) / 0.5, lv.motion_noise)


def test_level_none_is_noiseless():
    lv = uncertainty_level("none")
    rng = np.random.default_rng(3)
    d = np.linspace(0.1, 3.0, 15)
    np.testing.assert_array_equal(noisy_free_space(d, lv, rng), d)
    assert noisy_pose(Pose2D(1, 2, 3), lv, rng) == Pose2D(1, 2, 3)
    assert noisy_displacement(0.3, 0.1, 0.2, lv, rng) == (0.3, 0.1, 0.2)


@pytest.mark.parametrize("name", ["none", "medium", "heavy"])
def test_world_applies_the_levels(name):
    lv = uncertainty_level(name)
    robot = Pose2D(-1.0, 0.0, 0.0)
    with FieldWorld(seed=5, uncertainty=name, robot_pose=robot, obstacles=[Obstacle(0.5, 0.0)]) as w:
        centre = np.array([w.perceive().free_space.distances_m[7] for _ in range(600)])
        pose_err = np.array([w.perceive().believed_pose.x_m - robot.x_m for _ in range(600)])
        moves = []
        for _ in range(300):
            w.place_robot(robot)
            w.move_relative(1.0, 0.0, 0.0)
            moves.append(w.truth().robot_pose.x_m - robot.x_m - 1.0)
    # The obstacle's face is 1.35 m ahead in slot 7.
    rel = centre / 1.35 - 1.0
    if name == "none":
        assert np.all(rel == pytest.approx(0.0, abs=1e-9))
        assert np.all(pose_err == 0.0) and np.all(np.abs(moves) < 1e-12)
        return
    assert np.abs(rel).max() <= lv.free_space_noise + 1e-9
    assert np.abs(rel).max() > 0.9 * lv.free_space_noise
    assert np.abs(pose_err).max() <= 3.0 * lv.self_position_noise + 1e-9
    assert np.abs(pose_err).max() > 0.9 * 3.0 * lv.self_position_noise
    assert np.abs(moves).max() <= lv.motion_noise + 1e-9
    assert np.abs(moves).max() > 0.9 * lv.motion_noise
