"""LoLA's messages (NAO V6, NAOqi 2.8's low-level socket): msgpack maps, strictly checked.

LoLA (the server, on the robot's Unix socket ``/tmp/robocup``) sends one *sensor map* every
12 ms (83.33 Hz); the client answers each with one *actuator map*. Both are msgpack maps of
string keys to arrays of numbers (float32 on the wire), in LoLA's own joint order of 25
joints (one HipYawPitch: the V6 has a single motor for both hips), as the RoboCup SPL
community documents them (the ``ros-sports/nao_lola`` project is an open reference).

This module turns bytes into checked values and back; it never guesses. A sensor map is
accepted only if every key this project reads is there with exactly its documented length,
every value is a finite number, and nothing in the message is larger than a LoLA message
can be; anything else is a :class:`LolaWireError` whose message names the key and the
reason. Keys this project does not read are ignored (a later LoLA may add some).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import msgpack
import numpy as np

from robot_side.nao_model.body import BODY_JOINT_NAMES, HIP_YAW_PITCH_MASTER, HIP_YAW_PITCH_SLAVE, JOINT_INDEX

DEFAULT_SOCKET_PATH = "/tmp/robocup"
FRAME_PERIOD_S = 0.012
FRAME_RATE_HZ = 1.0 / FRAME_PERIOD_S
# A real LoLA sensor map is 896 bytes; nothing sane is larger than this.
MAX_MESSAGE_BYTES = 16384

# LoLA's joint order (25 joints; RHipYawPitch is not there: it is LHipYawPitch's motor).
LOLA_JOINT_NAMES: tuple[str, ...] = (
    "HeadYaw", "HeadPitch", "LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll", "LWristYaw",
    "LHipYawPitch", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch", "LAnkleRoll", "RHipRoll",
    "RHipPitch", "RKneePitch", "RAnklePitch", "RAnkleRoll", "RShoulderPitch", "RShoulderRoll", "RElbowYaw",
    "RElbowRoll", "RWristYaw", "LHand", "RHand",
)
N_LOLA_JOINTS = len(LOLA_JOINT_NAMES)
# body index of each LoLA joint, and the LoLA index each body joint reads from.
LOLA_TO_BODY = np.array([JOINT_INDEX[n] for n in LOLA_JOINT_NAMES])
BODY_FROM_LOLA = np.array([LOLA_JOINT_NAMES.index(HIP_YAW_PITCH_MASTER if n == HIP_YAW_PITCH_SLAVE else n)
                           for n in BODY_JOINT_NAMES])

# Sensor map keys this project reads, and their lengths.
SENSOR_LENGTHS: dict[str, int] = {
    "Position": N_LOLA_JOINTS, "Stiffness": N_LOLA_JOINTS, "Temperature": N_LOLA_JOINTS,
    "Current": N_LOLA_JOINTS, "Status": N_LOLA_JOINTS,
    "Battery": 4,  # charge (0..1), status, current (A), temperature
    "Accelerometer": 3, "Gyroscope": 3, "Angles": 2,
    "FSR": 8,  # LFoot FL, FR, RL, RR, then RFoot; kg
    "Touch": 14, "Sonar": 2,
}
# Actuator map keys LoLA takes, and their lengths (LEDs: 0..1 per channel).
ACTUATOR_LENGTHS: dict[str, int] = {
    "Position": N_LOLA_JOINTS, "Stiffness": N_LOLA_JOINTS,
    "Chest": 3, "LEar": 10, "REar": 10, "LEye": 24, "REye": 24, "LFoot": 3, "RFoot": 3, "Skull": 12, "Sonar": 2,
}
# The chest LED colours this project shows (RGB 0..1).
CHEST_DRIVING = (0.0, 1.0, 0.0)
CHEST_RESTING = (1.0, 0.5, 0.0)
CHEST_RESTED = (0.0, 0.0, 1.0)


class LolaWireError(ValueError):
    """A LoLA message that is not what the protocol says; the message names the reason."""


def unpacker() -> msgpack.Unpacker:
    """A streaming msgpack reader bounded to LoLA's message sizes (hostile input cannot grow it)."""
    return msgpack.Unpacker(
        raw=False, max_buffer_size=4 * MAX_MESSAGE_BYTES, max_str_len=256, max_bin_len=0, max_ext_len=0,
        max_array_len=64, max_map_len=64, strict_map_key=True,
    )


def _numbers(key: str, value: Any, length: int) -> np.ndarray:
    if not isinstance(value, (list, tuple)):
        raise LolaWireError(f"key {key!r}: expected an array of {length} numbers, got {type(value).__name__}")
    if len(value) != length:
        raise LolaWireError(f"key {key!r}: {len(value)} values, expected {length}")
    for i, v in enumerate(value):
        # bool is an int in Python; LoLA never sends one where a number belongs.
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise LolaWireError(f"key {key!r}[{i}]: {type(v).__name__} is not a number")
        if not math.isfinite(v):
            raise LolaWireError(f"key {key!r}[{i}]: {v} is not finite")
    return np.asarray(value, dtype=float)


@dataclass(frozen=True)
class SensorMap:
    """One LoLA sensor map, checked; joint arrays in LoLA's order (``LOLA_JOINT_NAMES``)."""

    values: dict[str, np.ndarray]

    def __getitem__(self, key: str) -> np.ndarray:
        return self.values[key]

    def body(self, key: str) -> np.ndarray:
        """A per-joint key in ``BODY_JOINT_NAMES`` order (26; RHipYawPitch reads LHipYawPitch)."""
        return self.values[key][BODY_FROM_LOLA]


def check_sensor_map(message: Any) -> SensorMap:
    """A decoded message as a :class:`SensorMap`, or :class:`LolaWireError` naming what is wrong."""
    if not isinstance(message, dict):
        raise LolaWireError(f"a sensor map must be a msgpack map, got {type(message).__name__}")
    values = {}
    for key, length in SENSOR_LENGTHS.items():
        if key not in message:
            raise LolaWireError(f"key {key!r} is missing")
        values[key] = _numbers(key, message[key], length)
    stiffness = values["Stiffness"]
    if np.any(stiffness < -1e-3) or np.any(stiffness > 1.0 + 1e-3):
        raise LolaWireError("key 'Stiffness': values outside 0..1")
    return SensorMap(values)


def decode_sensor_map(data: bytes) -> SensorMap:
    """One whole message's bytes -> :class:`SensorMap` (:class:`LolaWireError` if it is not one)."""
    if len(data) > MAX_MESSAGE_BYTES:
        raise LolaWireError(f"message of {len(data)} bytes (a LoLA sensor map is 896)")
    reader = unpacker()
    reader.feed(data)
    try:
        message = reader.unpack()
    except msgpack.OutOfData as exc:
        raise LolaWireError(f"truncated message ({len(data)} bytes)") from exc
    except (ValueError, msgpack.UnpackException) as exc:
        raise LolaWireError(f"not msgpack: {exc}") from exc
    if reader.tell() != len(data):
        raise LolaWireError(f"{len(data) - reader.tell()} bytes after the map")
    return check_sensor_map(message)


def encode_sensor_map(values: dict[str, Any]) -> bytes:
    """A sensor map's bytes (float32 numbers; ``Status`` as integers), as LoLA sends it."""
    out: dict[str, Any] = {}
    for key, value in values.items():
        if key == "Status":
            out[key] = [int(v) for v in value]
        elif key == "RobotConfig":
            out[key] = [str(v) for v in value]
        else:
            out[key] = [float(v) for v in value]
    return msgpack.packb(out, use_single_float=True)


def body_to_lola(q_body: np.ndarray) -> np.ndarray:
    """(26,) body-order values -> (25,) LoLA order (RHipYawPitch dropped: one motor)."""
    return np.asarray(q_body, dtype=float)[LOLA_TO_BODY]


def encode_actuator_map(position_body_rad: np.ndarray, stiffness_body: np.ndarray,
                        chest_rgb: tuple[float, float, float] | None = None) -> bytes:
    """The answer to one frame: positions and stiffnesses (body order in, LoLA order out)."""
    message: dict[str, Any] = {
        "Position": [float(v) for v in body_to_lola(position_body_rad)],
        "Stiffness": [float(v) for v in body_to_lola(stiffness_body)],
    }
    if chest_rgb is not None:
        message["Chest"] = [float(v) for v in chest_rgb]
    return msgpack.packb(message, use_single_float=True)


def check_actuator_map(message: Any) -> dict[str, np.ndarray]:
    """A decoded actuator map's keys -> values, checked (the simulated LoLA's side)."""
    if not isinstance(message, dict):
        raise LolaWireError(f"an actuator map must be a msgpack map, got {type(message).__name__}")
    out = {}
    for key, value in message.items():
        if key not in ACTUATOR_LENGTHS:
            raise LolaWireError(f"unknown actuator key {key!r}")
        out[key] = _numbers(key, value, ACTUATOR_LENGTHS[key])
    return out
