"""What the simulated robot perceives (thesis 5.3, 7.1, 7.2): the visual sonar and the ball.

A laser stands in for the Visual Sonar: per free-space slot, ``RAYS_PER_SLOT`` PyBullet rays
cast ``SONAR_HEIGHT_M`` above the floor (over the ball, under every obstacle's top), the
minimum distance kept ("anything non-green is an obstacle"). The level's free-space noise
is added by the world (``uncertainty_levels.noisy_free_space``); the ball's sighting carries
its own share of that noise here.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from robot_side.link.field_geometry import N_SLOTS, SLOT_CENTRES_RAD, SLOT_WIDTH_RAD, Pose2D, wrap_angle
from robot_side.link.task_wire import MAX_FREE_DISTANCE_M
from sim_bridge.field.geometry import ROBOT_RADIUS_M
from sim_bridge.field.uncertainty_levels import UncertaintyLevel

# Rays are cast this high (over the ball, under every obstacle's top).
SONAR_HEIGHT_M = 0.10
RAYS_PER_SLOT = 5
# The world model tracks the ball across the field (A.2.2): in front is enough to see it.
BALL_VIEW_DISTANCE_M = 8.0


def sonar(client_id: int, pose: Pose2D) -> np.ndarray:
    """(15,) noiseless free distance per slot from ``pose``: the minimum over
    ``RAYS_PER_SLOT`` rays spread inside each slot, or MAX_FREE_DISTANCE_M."""
    offsets = np.linspace(-0.4, 0.4, RAYS_PER_SLOT) * SLOT_WIDTH_RAD
    bearings = (pose.theta_rad + SLOT_CENTRES_RAD[:, None] + offsets[None, :]).ravel()
    start = [pose.x_m, pose.y_m, SONAR_HEIGHT_M]
    ends = np.stack(
        [
            pose.x_m + MAX_FREE_DISTANCE_M * np.cos(bearings),
            pose.y_m + MAX_FREE_DISTANCE_M * np.sin(bearings),
            np.full(bearings.shape, SONAR_HEIGHT_M),
        ],
        axis=1,
    )
    hits = p.rayTestBatch([start] * len(bearings), ends.tolist(), physicsClientId=client_id)
    frac = np.array([h[2] if h[0] >= 0 else 1.0 for h in hits])
    return (frac * MAX_FREE_DISTANCE_M).reshape(N_SLOTS, RAYS_PER_SLOT).min(axis=1)


def see_ball(client_id: int, pose: Pose2D, ball_xy_m: tuple[float, float], *, in_goal: bool,
             occlusion: bool, level: UncertaintyLevel, rng: np.random.Generator) -> tuple[float, float] | None:
    """(distance_m, bearing_rad) of the ball from the true ``pose``, if in view: in front (the
    head scan covers 180 degrees), nearer than BALL_VIEW_DISTANCE_M, not hidden behind an
    obstacle (if ``occlusion``), and not in a goal. With free-space noise f the distance is
    scaled by 1 + U(-f/2, f/2) and the bearing moved by U(-f, f) * 6 deg."""
    dx, dy = ball_xy_m[0] - pose.x_m, ball_xy_m[1] - pose.y_m
    d = math.hypot(dx, dy)
    b = wrap_angle(math.atan2(dy, dx) - pose.theta_rad)
    if d > BALL_VIEW_DISTANCE_M or abs(b) > math.pi / 2 or in_goal:
        return None
    if occlusion and d > ROBOT_RADIUS_M:
        hit = p.rayTest(
            [pose.x_m, pose.y_m, SONAR_HEIGHT_M],
            [ball_xy_m[0], ball_xy_m[1], SONAR_HEIGHT_M],
            physicsClientId=client_id,
        )[0]
        if hit[0] >= 0 and hit[2] < 1.0:
            return None
    f = level.free_space_noise
    if f > 0.0:
        e_d, e_b = rng.uniform(-f, f, size=2)
        d *= 1.0 + 0.5 * e_d
        b = wrap_angle(b + e_b * SLOT_WIDTH_RAD / 2)
    return (d, b)
