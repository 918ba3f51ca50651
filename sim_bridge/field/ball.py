"""The ball and the kicks (thesis A.2.4, 5.7): a portfolio of kicks with spread, and rolling.

The ball is a sphere of radius 0.0325 m rolling with constant deceleration
``BALL_DECELERATION_MPS2`` (so a kick's distance is exactly controllable), bouncing off
obstacles and posts with restitution ``BALL_RESTITUTION``, integrated at 20 ms steps. It
stops where it leaves the field (``out``) or 0.1 m behind the goal line inside a goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_side.link.field_geometry import FIELD_LENGTH_M, FIELD_WIDTH_M, GOAL_WIDTH_M, Pose2D, wrap_angle
from sim_bridge.field.uncertainty_levels import UncertaintyLevel

BALL_RADIUS_M = 0.0325
BALL_DECELERATION_MPS2 = 0.4
BALL_RESTITUTION = 0.5
BALL_STEP_S = 0.02
KICK_MOTION_TIME_S = 1.5
# The ball is kickable when it lies this far in front of the robot centre (robot frame).
KICK_REACH_X_M = (0.08, 0.35)
KICK_REACH_HALF_Y_M = 0.12


@dataclass(frozen=True)
class KickSpec:
    """One kick of the portfolio (A.2.4: strong and weak variants).

    Attributes:
        nominal_distance_m: mean rolling distance on an open field.
        distance_spread: base relative spread of the distance, uniform +-; the level's
            motion noise is added to it.
        direction_spread_rad: base direction spread, uniform +-; the level's motion noise
            times pi/2 is added to it (heavy: +12 % -> +10.8 deg).
    """

    nominal_distance_m: float
    distance_spread: float
    direction_spread_rad: float


# 5.7: failures came "from the high variance in both the kick distance and the kick
# direction"; these spreads are that variance (uniform, +-).
KICKS: dict[str, KickSpec] = {
    # The strong shoot: long range, towards the goal centre.
    "shoot": KickSpec(4.0, 0.20, math.radians(5.0)),
    # The weak dribble: nominally 100 cm (chapter 5).
    "dribble": KickSpec(1.0, 0.25, math.radians(10.0)),
}


@dataclass(frozen=True)
class KickResult:
    """What one kick did.

    Attributes:
        kind: "shoot" or "dribble".
        touched: the ball was within reach (otherwise nothing moved).
        distance_m: how far the ball's centre travelled (path length).
        direction_rad: field heading the ball was sent in (after the spread).
        time_s: kick motion plus rolling time.
        outcome: "in_play", "scored", "own_goal" or "out".
    """

    kind: str
    touched: bool
    distance_m: float
    direction_rad: float
    time_s: float
    outcome: str


def in_reach(pose: Pose2D, ball_xy_m: tuple[float, float]) -> bool:
    """The ball lies in front of the robot's feet, where a kick touches it."""
    dx, dy = ball_xy_m[0] - pose.x_m, ball_xy_m[1] - pose.y_m
    c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
    fx, fy = c * dx + s * dy, -s * dx + c * dy
    return KICK_REACH_X_M[0] <= fx <= KICK_REACH_X_M[1] and abs(fy) <= KICK_REACH_HALF_Y_M


def kick_draw(spec: KickSpec, heading_rad: float, *, level: UncertaintyLevel,
              rng: np.random.Generator) -> tuple[float, float]:
    """(distance_m, field direction_rad) of one kick towards ``heading_rad``: the kick's
    spread, base plus the level's motion noise."""
    m = level.motion_noise
    e_d, e_a = rng.uniform(-1.0, 1.0, size=2)
    distance = spec.nominal_distance_m * max(0.0, 1.0 + e_d * (spec.distance_spread + m))
    direction = wrap_angle(heading_rad + e_a * (spec.direction_spread_rad + m * math.pi / 2))
    return distance, direction


def roll(ball_xy_m: tuple[float, float], boxes: np.ndarray, distance_m: float,
         direction_rad: float) -> tuple[tuple[float, float], str, float, float]:
    """(where the ball stops, its state "in_play"/"scored"/"own_goal"/"out", path length m,
    rolling time s) of a ball sent ``distance_m`` towards ``direction_rad`` among ``boxes``."""
    a = BALL_DECELERATION_MPS2
    v = math.sqrt(2.0 * a * distance_m)
    vx, vy = v * math.cos(direction_rad), v * math.sin(direction_rad)
    x, y = ball_xy_m
    b = boxes
    r = BALL_RADIUS_M
    travelled = t = 0.0
    half_l, half_w, half_g = FIELD_LENGTH_M / 2, FIELD_WIDTH_M / 2, GOAL_WIDTH_M / 2
    while v > 1e-6:
        dt = min(BALL_STEP_S, v / a)
        # Constant deceleration: the step's mean speed is v - a*dt/2.
        step = (v - 0.5 * a * dt) * dt
        ux, uy = vx / v, vy / v
        nx, ny = x + ux * step, y + uy * step
        # Bounce off the first box the ball centre entered (boxes grown by the radius).
        px = b[:, 2] + r - np.abs(nx - b[:, 0])
        py = b[:, 3] + r - np.abs(ny - b[:, 1])
        inside = np.flatnonzero((px > 0) & (py > 0))
        v -= a * dt
        t += dt
        if inside.size:
            i = int(inside[0])
            if px[i] < py[i]:
                nx = b[i, 0] + math.copysign(b[i, 2] + r, x - b[i, 0])
                ux = -ux
            else:
                ny = b[i, 1] + math.copysign(b[i, 3] + r, y - b[i, 1])
                uy = -uy
            v *= BALL_RESTITUTION
        travelled += math.hypot(nx - x, ny - y)
        # Goal line crossings (x = +-3): inside the mouth is a goal, outside is out.
        for gx, state in ((half_l, "scored"), (-half_l, "own_goal")):
            if (x < gx <= nx) if gx > 0 else (nx <= gx < x):
                yc = y + (ny - y) * (gx - x) / (nx - x)
                if abs(yc) < half_g:
                    return (gx + math.copysign(0.1, gx), yc), state, travelled, t
                return (gx, yc), "out", travelled, t
        if abs(ny) > half_w:
            return (nx, math.copysign(half_w, ny)), "out", travelled, t
        x, y = nx, ny
        vx, vy = v * ux, v * uy
    return (x, y), "in_play", travelled, t
