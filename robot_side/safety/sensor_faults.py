"""Sensor faults: every frame is checked where it leaves the endpoint, and unknown is never fine.

A frame is *faulty* when a field has the wrong shape, a value is not finite (NaN, inf), or
the endpoint could not read a key at all (NAOqi's ALMemory answering ``None``; the endpoint
lists such keys in ``SensorFrame.missing_keys``). Each fault is counted by kind and field,
``"<kind>:<field>"`` with kind one of :data:`FAULT_KINDS`, e.g. ``"non_finite:torso_angle_rad"``.

The daemon never controls from a faulty frame: it uses the last valid frame's values for
smoothing and the measured joints, applies no correction, and counts an unknown torso tilt
towards a fall (``robot_side.safety.limits.FallDetector``). After ``limit_in_row`` faulty frames in a
row :meth:`SensorFaultMonitor.check` raises :class:`SensorFaultError`, which ends the run in
the safe posture with its own exit code (``robot_side.safety.failure``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_side.endpoints.protocol import (
    ACCELEROMETER_KEYS,
    FSR_KEYS,
    GYROSCOPE_KEYS,
    JOINT_POSITION_KEYS,
    TORSO_ANGLE_KEYS,
    SensorFrame,
)
from robot_side.nao_model.body import BODY_JOINT_NAMES

FAULT_KINDS = ("missing", "non_finite", "shape")

# Field -> (shape, the ALMemory keys it is read from).
FRAME_FIELDS: dict[str, tuple[tuple[int, ...], tuple[str, ...]]] = {
    "accelerometer_mps2": ((3,), ACCELEROMETER_KEYS),
    "gyroscope_radps": ((3,), GYROSCOPE_KEYS),
    "torso_angle_rad": ((2,), TORSO_ANGLE_KEYS),
    "joint_positions_rad": ((len(BODY_JOINT_NAMES),), JOINT_POSITION_KEYS),
    "fsr_kg": ((8,), FSR_KEYS),
}
_FIELD_OF_KEY = {key: name for name, (_, keys) in FRAME_FIELDS.items() for key in keys}


def frame_faults(frame: SensorFrame) -> tuple[str, ...]:
    """The faults of one frame as ``"<kind>:<field>"`` (empty: the frame is valid)."""
    faults: list[str] = []
    missing_fields = {_FIELD_OF_KEY.get(k, "unknown_key") for k in getattr(frame, "missing_keys", ())}
    for name in sorted(missing_fields):
        faults.append(f"missing:{name}")
    for name, (shape, _) in FRAME_FIELDS.items():
        if name in missing_fields:
            continue
        try:
            value = np.asarray(getattr(frame, name), dtype=float)
        except (TypeError, ValueError):
            faults.append(f"shape:{name}")
            continue
        if value.shape != shape:
            faults.append(f"shape:{name}")
        elif not np.all(np.isfinite(value)):
            faults.append(f"non_finite:{name}")
    return tuple(faults)


class SensorFaultError(RuntimeError):
    """Too many faulty sensor frames in a row; ``faults`` names the last frame's faults."""

    def __init__(self, faults: tuple[str, ...], in_row: int, tick: int) -> None:
        super().__init__(f"{in_row} faulty sensor frames in a row up to tick {tick} ({', '.join(faults)})")
        self.faults = faults
        self.in_row = in_row
        self.tick = tick


@dataclass
class SensorFaultMonitor:
    """Counts faulty frames by kind and raises after ``limit_in_row`` in a row.

    Attributes:
        limit_in_row: faulty frames in a row that end the run (>= 1).
        counts: faults seen so far, by ``"<kind>:<field>"``.
        faulty_frames: frames with at least one fault.
        in_row: the current run of faulty frames.
    """

    limit_in_row: int = 5

    def __post_init__(self) -> None:
        if self.limit_in_row < 1:
            raise ValueError(f"limit_in_row must be >= 1, got {self.limit_in_row}")
        self.counts: dict[str, int] = {}
        self.faulty_frames = 0
        self.in_row = 0
        self.last_valid: SensorFrame | None = None

    def check(self, frame: SensorFrame, tick: int) -> tuple[str, ...]:
        """The frame's faults (counted); raises :class:`SensorFaultError` past the limit."""
        faults = frame_faults(frame)
        if not faults:
            self.in_row = 0
            self.last_valid = frame
            return faults
        self.faulty_frames += 1
        self.in_row += 1
        for f in faults:
            self.counts[f] = self.counts.get(f, 0) + 1
        if self.in_row >= self.limit_in_row:
            raise SensorFaultError(faults, self.in_row, tick)
        return faults
