"""Safety between the controller and the endpoint: joint limits, joint speed, falls.

Every command is clipped to the joint limits (``clamp_to_limits``, which also mirrors
HipYawPitch) and then to a maximum change per tick, so a sudden correction or a jump in the
model can never ask a motor for more than it (or the configured cap) allows. A fall is
detected from the robot's own torso angle, debounced so one noisy reading does not stop a
walk, and latched: after a fall the daemon holds :func:`safe_posture` until restarted.
"""

from __future__ import annotations

import numpy as np

from robot_side.nao_model.body import JOINT_INDEX, MAX_VELOCITY_RADPS, clamp_to_limits

# A low crouch: knees bent, the torso over the feet, arms down. A fallen or falling Nao
# is safest with its centre of mass low and its joints away from their limits.
_SAFE_POSTURE_RAD = {
    "LShoulderPitch": 1.4, "RShoulderPitch": 1.4,
    "LShoulderRoll": 0.15, "RShoulderRoll": -0.15,
    "LElbowRoll": -0.5, "RElbowRoll": 0.5,
    "LHipPitch": -0.7, "RHipPitch": -0.7,
    "LKneePitch": 1.4, "RKneePitch": 1.4,
    "LAnklePitch": -0.7, "RAnklePitch": -0.7,
}


def safe_posture() -> np.ndarray:
    """The (26,) crouch the daemon holds after a fall."""
    q = np.zeros(len(MAX_VELOCITY_RADPS))
    for name, value in _SAFE_POSTURE_RAD.items():
        q[JOINT_INDEX[name]] = value
    return clamp_to_limits(q)


class CommandLimiter:
    """Joint limits plus a per-tick step limit of ``min(max_joint_speed_radps, joint max) * period_s``."""

    def __init__(self, *, max_joint_speed_radps: float, period_s: float) -> None:
        if max_joint_speed_radps <= 0 or period_s <= 0:
            raise ValueError("max_joint_speed_radps and period_s must be > 0")
        self.max_step_rad = np.minimum(max_joint_speed_radps, MAX_VELOCITY_RADPS) * period_s
        self.clipped_ticks = 0
        self.speed_limited_ticks = 0

    def limit(self, command: np.ndarray, previous_rad: np.ndarray) -> np.ndarray:
        """The safe command for this tick, given the previous command (or measured joints)."""
        clamped = clamp_to_limits(np.asarray(command, dtype=float))
        if not np.array_equal(clamped, command):
            self.clipped_ticks += 1
        prev = np.asarray(previous_rad, dtype=float)
        step = np.clip(clamped - prev, -self.max_step_rad, self.max_step_rad)
        out = prev + step
        if not np.array_equal(out, clamped):
            self.speed_limited_ticks += 1
        # The step limit works per joint; re-mirror HipYawPitch and re-check limits.
        return clamp_to_limits(out)


class FallDetector:
    """Torso roll or pitch beyond ``fall_angle_rad`` for ``debounce_ticks`` ticks in a row; latched.

    An unknown tilt (NaN, inf, a missing reading) counts as beyond the angle: a robot whose
    IMU cannot say it is upright is never judged upright (``unknown_tilt_ticks`` counts them).
    """

    def __init__(self, *, fall_angle_rad: float = 0.7, debounce_ticks: int = 3) -> None:
        if fall_angle_rad <= 0 or debounce_ticks < 1:
            raise ValueError("fall_angle_rad must be > 0 and debounce_ticks >= 1")
        self.fall_angle_rad = float(fall_angle_rad)
        self.debounce_ticks = int(debounce_ticks)
        self._over = 0
        self.fallen = False
        self.fell_at_tick: int | None = None
        self.unknown_tilt_ticks = 0

    def update(self, torso_angle_rad: np.ndarray, tick: int = 0) -> bool:
        """Feed this tick's (roll, pitch); return whether the robot has fallen (latched)."""
        if self.fallen:
            return True
        angles = np.asarray(torso_angle_rad, dtype=float)
        unknown = angles.size == 0 or not bool(np.all(np.isfinite(angles)))
        self.unknown_tilt_ticks += int(unknown)
        beyond = unknown or float(np.max(np.abs(angles))) > self.fall_angle_rad
        self._over = self._over + 1 if beyond else 0
        if self._over >= self.debounce_ticks:
            self.fallen = True
            self.fell_at_tick = tick
        return self.fallen

    def reset(self) -> None:
        self._over = 0
        self.fallen = False
        self.fell_at_tick = None
