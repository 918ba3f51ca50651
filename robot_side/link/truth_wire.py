"""Ground truth on the wire: what a simulated robot's daemon broadcasts for scripted teachers.

A person chasing the robot *sees* its tilt; a scripted teacher in another process needs that
as data. A daemon whose endpoint is a ``GroundTruthSource`` publishes one message per tick on
:func:`truth_key` (``<prefix>/<robot>/state/truth``).
It is never a robot input: only the teacher's side subscribes.

Layout (little endian, 64 bytes): magic ``b"MRGT"``, version u16, flags u16 (bit 0: fallen),
tick i64, t_send_mono_ns i64, then 10 f32: base_position_m (3), base_rpy_rad (3),
com_position_m (3), distance_walked_m (1).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

MAGIC = b"MRGT"
VERSION = 1
_HEADER = struct.Struct("<4sHHqq")
_BODY = struct.Struct("<10f")
SIZE = _HEADER.size + _BODY.size


class TruthWireError(ValueError):
    """A ground-truth message that cannot be decoded; the message says why."""


@dataclass(frozen=True)
class TruthMessage:
    """One tick of ground truth as received (a ``robot_side.endpoints.protocol.GroundTruth`` plus tick and time)."""

    tick: int
    t_send_mono_ns: int
    base_position_m: np.ndarray
    base_rpy_rad: np.ndarray
    com_position_m: np.ndarray
    fallen: bool
    distance_walked_m: float


def truth_key(state_key: str) -> str:
    """The ground-truth key beside a daemon's state key (``Keys(...).state + "/truth"``)."""
    return f"{state_key}/truth"


def encode_truth(tick: int, t_send_mono_ns: int, truth: object) -> bytes:
    """Encode a ``GroundTruth``-like object (base_position_m, base_rpy_rad, com_position_m, fallen,
    distance_walked_m)."""
    values = [*np.asarray(truth.base_position_m, dtype=float).reshape(3),
              *np.asarray(truth.base_rpy_rad, dtype=float).reshape(3),
              *np.asarray(truth.com_position_m, dtype=float).reshape(3),
              float(truth.distance_walked_m)]
    if not all(math.isfinite(v) for v in values):
        raise TruthWireError("ground truth holds non-finite values")
    flags = 1 if bool(truth.fallen) else 0
    return _HEADER.pack(MAGIC, VERSION, flags, int(tick), int(t_send_mono_ns)) + _BODY.pack(*values)


def decode_truth(data: bytes) -> TruthMessage:
    if len(data) != SIZE:
        raise TruthWireError(f"ground truth message is {len(data)} bytes, expected {SIZE}")
    magic, version, flags, tick, t_ns = _HEADER.unpack_from(data, 0)
    if magic != MAGIC:
        raise TruthWireError(f"bad magic {magic!r}")
    if version != VERSION:
        raise TruthWireError(f"version {version} is not {VERSION}")
    v = np.array(_BODY.unpack_from(data, _HEADER.size), dtype=float)
    if not np.all(np.isfinite(v)):
        raise TruthWireError("non-finite values")
    return TruthMessage(tick=int(tick), t_send_mono_ns=int(t_ns), base_position_m=v[0:3], base_rpy_rad=v[3:6],
                        com_position_m=v[6:9], fallen=bool(flags & 1), distance_walked_m=float(v[9]))
