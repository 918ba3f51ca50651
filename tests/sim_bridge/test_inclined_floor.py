"""The optional inclined floor (uncertainty ``floor_slope_max_rad``): the draw, standing, falls."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from robot_side.endpoints.protocol import STANDARD_GRAVITY_MPS2 as G
from sim_bridge.sim_endpoint import FALLEN_TORSO_HEIGHT_M, SimNaoEndpoint
from sim_bridge.walk_uncertainty import DEFAULT_UNCERTAINTY, NO_UNCERTAINTY, draw_episode

MAX_RAD = 0.06


def _slope_draw(seed: int):
    return draw_episode(replace(NO_UNCERTAINTY, floor_slope_max_rad=MAX_RAD), np.random.default_rng([seed, 1]), 26)


def _seed_with(pred) -> int:
    return next(s for s in range(500) if pred(*_slope_draw(s).floor_slope_rp_rad))


def test_the_slope_is_bounded_any_direction_and_leaves_the_other_draws_alone():
    slopes = np.array([_slope_draw(s).floor_slope_rp_rad for s in range(300)])
    size = np.hypot(slopes[:, 0], slopes[:, 1])
    assert size.max() <= MAX_RAD + 1e-12 and size.max() > 0.9 * MAX_RAD
    # Every way downhill occurs: both signs of roll and of pitch.
    assert (slopes[:, 0] > 0.02).any() and (slopes[:, 0] < -0.02).any()
    assert (slopes[:, 1] > 0.02).any() and (slopes[:, 1] < -0.02).any()
    # Turning the slope on changes no other per-episode draw.
    sloped = replace(DEFAULT_UNCERTAINTY, floor_slope_max_rad=MAX_RAD)
    a = draw_episode(DEFAULT_UNCERTAINTY, np.random.default_rng([7, 1]), 26)
    b = draw_episode(sloped, np.random.default_rng([7, 1]), 26)
    assert np.array_equal(a.joint_sensing_offset_rad, b.joint_sensing_offset_rad)
    assert np.array_equal(a.motor_strength, b.motor_strength)
    assert (a.floor_friction, a.carpet_seed) == (b.floor_friction, b.carpet_seed)
    assert a.floor_slope_rp_rad == (0.0, 0.0) and b.floor_slope_rp_rad != (0.0, 0.0)


def test_standing_on_an_inclined_floor_the_robot_leans_with_it_and_the_sensors_show_the_slope():
    seed = _seed_with(lambda r, p: abs(r) > 0.025 and abs(p) > 0.025)
    with SimNaoEndpoint(seed=seed, uncertainty={"floor_slope_max_rad": MAX_RAD}) as ep:
        roll, pitch = ep.floor.slope_rp_rad
        for _ in range(100):
            ep.command_joints(ep.initial_joint_positions_rad)
            ep.step_tick()
        truth, frame = ep.ground_truth(), ep.read_sensors()
    assert not truth.fallen
    # Feet flat on the floor: the torso stands perpendicular to it, tilted by the slope.
    assert truth.base_rpy_rad[0] == pytest.approx(roll, abs=0.01)
    assert truth.base_rpy_rad[1] == pytest.approx(pitch, abs=0.015)
    assert frame.accelerometer_mps2[0] == pytest.approx(G * math.sin(pitch), abs=0.2)
    assert frame.accelerometer_mps2[1] == pytest.approx(-G * math.sin(roll) * math.cos(pitch), abs=0.2)
    assert frame.fsr_kg.sum() == pytest.approx(5.305 * math.cos(math.hypot(roll, pitch)), rel=0.06)


def test_a_fall_is_judged_by_height_above_the_inclined_floor_not_world_height():
    seed = _seed_with(lambda r, p: p > 0.04)  # the floor descends along +x (walking downhill)
    with SimNaoEndpoint(seed=seed, uncertainty={"floor_slope_max_rad": MAX_RAD}) as ep:
        floor = ep.floor
        x = 5.0
        assert floor.plane_height_at(x, 0.0) == pytest.approx(-x * math.tan(floor.slope_rp_rad[1]), rel=0.05, abs=0.01)
        below = floor.plane_height_at(x, 0.0)
        # Upright 0.33 m above the floor 5 m downhill: below world height 0.2, but standing.
        ep.hold_torso((x, 0.0, below + 0.33), (0.0, 0.0, 0.0))
        assert below + 0.33 < FALLEN_TORSO_HEIGHT_M
        assert not ep.ground_truth().fallen
        ep.release_torso()
        ep.hold_torso((x, 0.0, below + 0.1), (0.0, 0.0, 0.0))
        assert ep.ground_truth().fallen
