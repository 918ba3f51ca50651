"""The holonomic robot of thesis 7.1: motion commands, their noise, contacts and odometry.

The robot is moved kinematically per command (never stepped at 240 Hz): no faster than
``MAX_SPEED_MPS`` and ``MAX_TURN_RADPS``; the executed displacement carries the level's
motion noise (``uncertainty_levels.noisy_displacement``); the path is sampled every
centimetre against every solid with the robot's disc; on contact the robot stops there and
the bump costs ``BUMP_TIME_S``. The belief moves by the *commanded* displacement (odometry),
so motion noise and localisation error both reach the plans of :func:`walk_to_command`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_side.link.field_geometry import Pose2D, wrap_angle
from robot_side.link.task_wire import MAX_SPEED_MPS
from sim_bridge.field.geometry import ROBOT_RADIUS_M, clearance_m
from sim_bridge.field.uncertainty_levels import UncertaintyLevel, noisy_displacement

MAX_TURN_RADPS = 0.5  # turning in place, roughly a Nao's omnidirectional walk
# What a bump into an obstacle costs beyond the walk up to it (at most the rest of the command).
BUMP_TIME_S = 1.0
_PATH_SAMPLE_M = 0.01


@dataclass(frozen=True)
class MotionResult:
    """What one motion command did.

    Attributes:
        time_s: simulated time it took.
        distance_m: distance actually travelled (true).
        collided: the robot touched an obstacle, goal part or wall and stopped there.
        completed: the whole commanded motion was executed (not cut by a collision).
    """

    time_s: float
    distance_m: float
    collided: bool
    completed: bool


def _speed(speed_mps: float) -> float:
    return min(max(float(speed_mps), 1e-6), MAX_SPEED_MPS)


def move(pose: Pose2D, belief: Pose2D, boxes: np.ndarray, dx_m: float, dy_m: float, dtheta_rad: float, *,
         level: UncertaintyLevel, rng: np.random.Generator,
         speed_mps: float = MAX_SPEED_MPS) -> tuple[Pose2D, Pose2D, MotionResult]:
    """(true pose, belief, result) after commanding a robot-frame displacement (holonomic:
    translate and turn at once) among ``boxes`` (geometry.box_array).

    The duration is ``max(length / speed, |dtheta| / MAX_TURN_RADPS)`` over the commanded
    and the executed motion, with speed clamped to MAX_SPEED_MPS. On contact the robot stops
    there and the time is the walk up to it plus BUMP_TIME_S (at most the rest of the
    commanded duration).
    """
    speed = _speed(speed_mps)
    ex, ey, eth = noisy_displacement(dx_m, dy_m, dtheta_rad, level, rng)
    # Timed by the larger of the commanded and the executed motion, so the true speed
    # never exceeds the limit, whatever the motion noise.
    duration = max(
        math.hypot(dx_m, dy_m) / speed, math.hypot(ex, ey) / speed, max(abs(dtheta_rad), abs(eth)) / MAX_TURN_RADPS
    )
    p0 = pose
    c, s = math.cos(p0.theta_rad), math.sin(p0.theta_rad)
    fx, fy = c * ex - s * ey, s * ex + c * ey
    n = max(1, int(math.ceil(math.hypot(fx, fy) / _PATH_SAMPLE_M)))
    t = np.linspace(0.0, 1.0, n + 1)
    clear = clearance_m(boxes, p0.x_m + t * fx, p0.y_m + t * fy) >= ROBOT_RADIUS_M
    # A robot already touching something may still move away from it.
    clear[0] = True
    blocked = np.flatnonzero(~clear)
    k = 1.0 if blocked.size == 0 else float(t[blocked[0] - 1])
    collided = blocked.size > 0
    new_pose = Pose2D(float(p0.x_m + k * fx), float(p0.y_m + k * fy), float(wrap_angle(p0.theta_rad + k * eth)))
    b = belief
    cb, sb = math.cos(b.theta_rad), math.sin(b.theta_rad)
    new_belief = Pose2D(
        b.x_m + k * (cb * dx_m - sb * dy_m), b.y_m + k * (sb * dx_m + cb * dy_m), wrap_angle(b.theta_rad + k * dtheta_rad)
    )
    # A bump is not free: the walk stops and recovers (so a robot pushing against an
    # obstacle still spends time and a time-limited loop ends).
    spent = k * duration + (min(BUMP_TIME_S, (1.0 - k) * duration) if collided else 0.0)
    return new_pose, new_belief, MotionResult(time_s=spent, distance_m=k * math.hypot(fx, fy), collided=collided,
                                              completed=not collided)


def velocity_command(vx_mps: float, vy_mps: float, omega_radps: float, dt_s: float) -> tuple[float, float, float]:
    """The displacement of holding a robot-frame velocity for ``dt_s`` (clamped to the limits)."""
    speed = math.hypot(vx_mps, vy_mps)
    k = MAX_SPEED_MPS / speed if speed > MAX_SPEED_MPS else 1.0
    omega = max(-MAX_TURN_RADPS, min(MAX_TURN_RADPS, omega_radps))
    return vx_mps * k * dt_s, vy_mps * k * dt_s, omega * dt_s


def walk_to_command(belief: Pose2D, x_m: float, y_m: float, *, heading_rad: float | None,
                    max_time_s: float | None, speed_mps: float) -> tuple[float, float, float]:
    """The robot-frame displacement towards the field point (x, y) planned from ``belief``,
    ending with ``heading_rad`` (default: facing it), cut to ``max_time_s`` (turn included)."""
    b = belief
    gx, gy = x_m - b.x_m, y_m - b.y_m
    c, s = math.cos(b.theta_rad), math.sin(b.theta_rad)
    dx, dy = c * gx + s * gy, -s * gx + c * gy
    if heading_rad is None:
        heading_rad = math.atan2(gy, gx) if math.hypot(gx, gy) > 1e-9 else b.theta_rad
    dth = wrap_angle(heading_rad - b.theta_rad)
    if max_time_s is not None:
        speed = _speed(speed_mps)
        needed = max(math.hypot(dx, dy) / speed, abs(dth) / MAX_TURN_RADPS)
        if needed > max_time_s > 0.0:
            k = max_time_s / needed
            dx, dy, dth = dx * k, dy * k, dth * k
        elif max_time_s <= 0.0:
            dx = dy = dth = 0.0
    return dx, dy, dth
