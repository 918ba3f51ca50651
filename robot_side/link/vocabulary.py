"""The walk's shared vocabulary: the sensor layout, the correction signals and their units.

Both sides of the wire speak it (teleop may import this module; it imports nothing of the
project), so a name is written once:

- the *model sensors* (thesis 4.2.1's S(t)): the seven readings the walk's sensor model, the
  smoother, the policies and the logs use, in this order (names as NAOqi's, units beside);
- the *correction signals* of each correction space (thesis 4.3.2 and 4.3.3), in the wire's
  channel order: joint space ``C_roll_left, C_pitch_left, C_roll_right, C_pitch_right`` (rad,
  added to the hips, the ankles compensate), task space ``C_x_left, C_y_left, C_x_right,
  C_y_right`` (m, feet offsets in the torso's x-y plane; the thesis's C_X^left ... C_Y^right).

Older teacher profiles named the task-space signals without the ``C_`` (``x_left``, ...), the
teacher's side once differing from the robot's. :data:`OLD_SIGNAL_NAMES` maps those to today's
names so such files keep loading (:func:`current_signal_name`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

# The model sensors S(t), in this order (names as SensorFrame / NAOqi).
MODEL_SENSOR_NAMES: tuple[str, ...] = (
    "AccelerometerX",
    "AccelerometerY",
    "AccelerometerZ",
    "GyroscopeX",
    "GyroscopeY",
    "AngleX",
    "AngleY",
)
# Their units, in the same order (SensorFrame's fields carry them in their names).
MODEL_SENSOR_UNITS: tuple[str, ...] = ("m/s^2", "m/s^2", "m/s^2", "rad/s", "rad/s", "rad", "rad")


def model_sensor_vector(frame: Any) -> np.ndarray:
    """The (7,) ``MODEL_SENSOR_NAMES`` values of a ``robot_side.endpoints.protocol.SensorFrame``:
    accelerometer x, y, z, gyroscope x, y, torso angle x, y."""
    return np.concatenate([
        np.asarray(frame.accelerometer_mps2, dtype=float),
        np.asarray(frame.gyroscope_radps, dtype=float)[:2],
        np.asarray(frame.torso_angle_rad, dtype=float),
    ])


# The correction spaces by their config / profile / log name ("joint" | "task").
CORRECTION_SPACES: tuple[str, ...] = ("joint", "task")
JOINT_SIGNAL_NAMES: tuple[str, ...] = ("C_roll_left", "C_pitch_left", "C_roll_right", "C_pitch_right")
TASK_SIGNAL_NAMES: tuple[str, ...] = ("C_x_left", "C_y_left", "C_x_right", "C_y_right")
SIGNAL_NAMES: dict[str, tuple[str, ...]] = {"joint": JOINT_SIGNAL_NAMES, "task": TASK_SIGNAL_NAMES}
# The unit of every signal of a space.
SIGNAL_UNITS: dict[str, str] = {"joint": "rad", "task": "m"}

# Signal names older files used -> today's (teacher profiles before the vocabulary was one).
OLD_SIGNAL_NAMES: dict[str, str] = {"x_left": "C_x_left", "y_left": "C_y_left",
                                    "x_right": "C_x_right", "y_right": "C_y_right"}


def signal_names(space: str) -> tuple[str, ...]:
    """The correction signals of ``space`` ("joint" or "task"), in the wire's channel order."""
    try:
        return SIGNAL_NAMES[space]
    except KeyError:
        raise ValueError(f"correction space {space!r} is not one of {CORRECTION_SPACES}") from None


def space_of_signals(names: tuple[str, ...] | list[str]) -> str | None:
    """The space whose signals ``names`` are (old names accepted), None for neither."""
    current = tuple(current_signal_name(n) for n in names)
    for space, known in SIGNAL_NAMES.items():
        if current == known:
            return space
    return None


def current_signal_name(name: str) -> str:
    """Today's name for a signal name, old or current (see :data:`OLD_SIGNAL_NAMES`)."""
    return OLD_SIGNAL_NAMES.get(name, name)
