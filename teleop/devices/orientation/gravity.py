"""Gravity -> roll and pitch, in rad, right-hand frame (thesis 4.3.1).

With the controller at rest its accelerometer measures the reaction to gravity, +1 g along
the body z axis when level. For roll phi (about x) and pitch theta (about y) that vector is
``(-sin theta, sin phi cos theta, cos phi cos theta)``; inverting it gives the formulas below.
The angles depend only on the direction of the vector, not its magnitude, so an uncalibrated
scale (units per g) does not change them.
"""

from __future__ import annotations

import math


def roll_pitch_from_accel(ax: float, ay: float, az: float) -> tuple[float, float]:
    """(roll, pitch) in rad from an accelerometer vector in any consistent unit."""
    roll = math.atan2(ay, az)
    pitch = math.atan2(-ax, math.sqrt(ay * ay + az * az))
    return roll, pitch


def accel_from_roll_pitch(roll: float, pitch: float, g: float = 1.0) -> tuple[float, float, float]:
    """The accelerometer vector (in units of ``g``) of a controller at rest at roll, pitch."""
    return (
        -g * math.sin(pitch),
        g * math.sin(roll) * math.cos(pitch),
        g * math.cos(roll) * math.cos(pitch),
    )
