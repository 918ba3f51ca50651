"""The five uncertainty levels of thesis section 7.3, and the one place their meaning lives.

Section 7.3 gives each level as three percentages of *uniform* noise: on the free-space
model, on the self position and on the motion. The thesis does not say "percent of what";
this module decides, once, and every user goes through these functions:

- **free-space noise f**: each slot's distance is multiplied by ``1 + U(-f, f)``
  (independently per slot and per decision) and clipped to ``[0, MAX_FREE_DISTANCE_M]``.
  That is the relative error of a ground projection (7.2.1.1), which grows with distance.
- **self-position noise s**: the believed pose is the true pose plus ``U(-s, s)`` times the
  half-range of each coordinate: x by ``s * 3 m`` (half the field length), y by ``s * 2 m``
  (half the width), heading by ``s * pi`` (half a turn). Low (2 %) is +-6 cm / +-4 cm /
  +-3.6 deg; heavy (8 %) +-24 cm / +-16 cm / +-14.4 deg, drawn afresh at every perception
  (Stage's "GPS distorted with white noise", 7.1).
- **motion noise m**: a commanded displacement of length L (robot frame) is executed with
  ``U(-m, m) * L`` extra along it and ``U(-m, m) * L`` across it, and a commanded turn
  dtheta with ``U(-m, m) * |dtheta|`` extra turn (drawn once per motion command). Kicks
  scale their spread by m too (see :mod:`sim_bridge.field.world`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_side.link.field_geometry import FIELD_LENGTH_M, FIELD_WIDTH_M, Pose2D, wrap_angle
from robot_side.link.task_wire import MAX_FREE_DISTANCE_M


@dataclass(frozen=True)
class UncertaintyLevel:
    """One row of thesis 7.3: amplitudes of uniform noise, as fractions (0.10 = 10 %).

    Attributes:
        name: "none", "low", "medium", "moderate" or "heavy".
        free_space_noise: relative amplitude on each free-space slot distance.
        self_position_noise: amplitude on the believed pose, as a fraction of each
            coordinate's half-range (3 m, 2 m, pi rad).
        motion_noise: relative amplitude on each executed displacement and turn.
    """

    name: str
    free_space_noise: float
    self_position_noise: float
    motion_noise: float


UNCERTAINTY_LEVEL_NAMES: tuple[str, ...] = ("none", "low", "medium", "moderate", "heavy")

UNCERTAINTY_LEVELS: dict[str, UncertaintyLevel] = {
    "none": UncertaintyLevel("none", 0.00, 0.00, 0.00),
    "low": UncertaintyLevel("low", 0.10, 0.02, 0.03),
    "medium": UncertaintyLevel("medium", 0.20, 0.04, 0.06),
    "moderate": UncertaintyLevel("moderate", 0.30, 0.06, 0.09),
    "heavy": UncertaintyLevel("heavy", 0.40, 0.08, 0.12),
}

# The half-ranges that turn the self-position percentage into metres and radians.
SELF_POSITION_SCALE_X_M = FIELD_LENGTH_M / 2
SELF_POSITION_SCALE_Y_M = FIELD_WIDTH_M / 2
SELF_POSITION_SCALE_THETA_RAD = math.pi


def uncertainty_level(level: str | UncertaintyLevel) -> UncertaintyLevel:
    """The level by name (or the level itself); ValueError names the allowed names."""
    if isinstance(level, UncertaintyLevel):
        return level
    try:
        return UNCERTAINTY_LEVELS[level]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown uncertainty level {level!r}; allowed: {', '.join(UNCERTAINTY_LEVEL_NAMES)}"
        ) from None


def noisy_free_space(distances_m: np.ndarray, level: UncertaintyLevel, rng: np.random.Generator) -> np.ndarray:
    """Slot distances with the level's relative uniform noise, clipped to the sonar range."""
    d = np.asarray(distances_m, dtype=float)
    if level.free_space_noise == 0.0:
        return d.copy()
    f = level.free_space_noise
    return np.clip(d * (1.0 + rng.uniform(-f, f, size=d.shape)), 0.0, MAX_FREE_DISTANCE_M)


def noisy_pose(pose: Pose2D, level: UncertaintyLevel, rng: np.random.Generator) -> Pose2D:
    """The believed pose: the true pose plus the level's uniform self-position noise."""
    s = level.self_position_noise
    if s == 0.0:
        return pose
    e = rng.uniform(-s, s, size=3)
    return Pose2D(
        float(pose.x_m + e[0] * SELF_POSITION_SCALE_X_M),
        float(pose.y_m + e[1] * SELF_POSITION_SCALE_Y_M),
        float(wrap_angle(pose.theta_rad + e[2] * SELF_POSITION_SCALE_THETA_RAD)),
    )


def noisy_displacement(
    dx_m: float, dy_m: float, dtheta_rad: float, level: UncertaintyLevel, rng: np.random.Generator
) -> tuple[float, float, float]:
    """The executed robot-frame displacement for a commanded one (motion noise, see module doc)."""
    m = level.motion_noise
    if m == 0.0:
        return dx_m, dy_m, dtheta_rad
    e_along, e_across, e_turn = rng.uniform(-m, m, size=3)
    length = math.hypot(dx_m, dy_m)
    if length > 0.0:
        ux, uy = dx_m / length, dy_m / length
        dx_m += e_along * length * ux - e_across * length * uy
        dy_m += e_along * length * uy + e_across * length * ux
    return float(dx_m), float(dy_m), float(dtheta_rad + e_turn * abs(dtheta_rad))
