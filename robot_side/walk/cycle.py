"""The walk cycle wc_j(t) and its per-phase sensor normal model (thesis 4.2.1).

A cycle file is a versioned ``.npz`` holding the mean joint command per phase, the sensor
model mu_s(t), sigma_s(t), and a JSON provenance record (who made it, from what, with
which parameters and seed, which advice operators changed it). :func:`resolve_cycle` is the
cycle ``[walk] cycle`` names; :func:`standing_cycle`, a synthetic one for tests and stand-ins.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from robot_side.endpoints.protocol import STANDARD_GRAVITY_MPS2
from robot_side.endpoints.standin import standing_posture
from robot_side.nao_model.body import BODY_JOINT_NAMES, JOINT_INDEX, clamp_to_limits
from robot_side.recording.npz_record import NpzRecordError, read_npz_record

# The sensors of the normal model, in this order, and their units (re-exported for cycle users).
from robot_side.link.vocabulary import MODEL_SENSOR_NAMES, MODEL_SENSOR_UNITS  # noqa: F401

if TYPE_CHECKING:
    from robot_side.config import DaemonConfig

log = logging.getLogger(__name__)

CYCLE_FORMAT = "mrmc.walk_cycle"
CYCLE_VERSION = 1


class CycleFileError(ValueError):
    """A cycle file that cannot be used; the message names the file and what is wrong."""


@dataclass(frozen=True)
class WalkCycle:
    """One walk cycle: T phases of (26,) body-order joint commands plus the sensor model.

    Attributes:
        commands_rad: (T, 26) mean joint command per phase, ``BODY_JOINT_NAMES`` order.
        sensor_mean: (T, S) mu_s(t) for ``MODEL_SENSOR_NAMES``.
        sensor_std: (T, S) sigma_s(t).
        period_s: control period the cycle was captured at (0.02).
        provenance: JSON-able record: engine parameters, seed, counts, advice history.
    """

    commands_rad: np.ndarray
    sensor_mean: np.ndarray
    sensor_std: np.ndarray
    period_s: float = 0.02
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t, j = self.commands_rad.shape
        if j != len(BODY_JOINT_NAMES):
            raise CycleFileError(f"commands have {j} joints, expected {len(BODY_JOINT_NAMES)}")
        expected = (t, len(MODEL_SENSOR_NAMES))
        if self.sensor_mean.shape != expected or self.sensor_std.shape != expected:
            raise CycleFileError(f"sensor model must be {expected}")
        if not (np.all(np.isfinite(self.commands_rad)) and np.all(np.isfinite(self.sensor_mean))):
            raise CycleFileError("cycle holds non-finite values")

    @property
    def length(self) -> int:
        """T, the number of ticks in one cycle."""
        return int(self.commands_rad.shape[0])

    def command(self, phase: int) -> np.ndarray:
        """wc(t) for phase t (taken modulo T)."""
        return self.commands_rad[phase % self.length]

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        meta = {"format": CYCLE_FORMAT, "version": CYCLE_VERSION, "period_s": self.period_s,
                "joint_names": list(BODY_JOINT_NAMES), "sensor_names": list(MODEL_SENSOR_NAMES),
                "provenance": self.provenance}
        with path.open("wb") as fh:
            np.savez_compressed(
                fh,
                commands_rad=self.commands_rad,
                sensor_mean=self.sensor_mean,
                sensor_std=self.sensor_std,
                meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
            )
        return path

    def with_commands(self, commands_rad: np.ndarray, advice: dict[str, Any]) -> WalkCycle:
        """A new cycle with changed commands and one more entry in the advice history."""
        prov = dict(self.provenance)
        prov["advice"] = [*prov.get("advice", []), advice]
        return WalkCycle(commands_rad, self.sensor_mean, self.sensor_std, self.period_s, prov)


def load_cycle(path: str | Path) -> WalkCycle:
    path = Path(path)
    names = ("commands_rad", "sensor_mean", "sensor_std")
    try:
        meta, stored = read_npz_record(path, required=names)
    except NpzRecordError as exc:
        raise CycleFileError(f"{path}: not a walk cycle file: {exc}") from exc
    arrays = {k: stored[k] for k in names}
    if meta.get("format") != CYCLE_FORMAT:
        raise CycleFileError(f"{path}: format {meta.get('format')!r} is not {CYCLE_FORMAT!r}")
    if meta.get("version") != CYCLE_VERSION:
        raise CycleFileError(f"{path}: version {meta.get('version')} is not {CYCLE_VERSION}")
    if tuple(meta.get("joint_names", ())) != BODY_JOINT_NAMES:
        raise CycleFileError(f"{path}: joint order differs from NAOqi Body order")
    if tuple(meta.get("sensor_names", ())) != MODEL_SENSOR_NAMES:
        raise CycleFileError(f"{path}: sensor names differ from {MODEL_SENSOR_NAMES}")
    try:
        return WalkCycle(period_s=float(meta["period_s"]), provenance=meta.get("provenance", {}), **arrays)
    except CycleFileError as exc:
        raise CycleFileError(f"{path}: {exc}") from exc


def standing_cycle(*, length: int = 52, sway_rad: float = 0.04, period_s: float = 0.02) -> WalkCycle:
    """A synthetic stand-in "walk": the standing crouch with a small hip-roll sway (ankles compensate).

    Used when no captured cycle exists yet (``[walk] cycle = "standing"``) and by tests. Its
    sensor model is upright gravity with a generous spread.
    """
    base = standing_posture()
    phase = np.arange(length) / length * 2.0 * math.pi
    commands = np.tile(base, (length, 1))
    sway = sway_rad * np.sin(phase)
    for side in "LR":
        commands[:, JOINT_INDEX[f"{side}HipRoll"]] += sway
        commands[:, JOINT_INDEX[f"{side}AnkleRoll"]] -= sway
    # A small alternating hip-pitch swing so the toy odometry sees strides.
    commands[:, JOINT_INDEX["LHipPitch"]] += 0.5 * sway_rad * np.cos(phase)
    commands[:, JOINT_INDEX["RHipPitch"]] -= 0.5 * sway_rad * np.cos(phase)
    commands = np.array([clamp_to_limits(row) for row in commands])
    mean = np.zeros((length, len(MODEL_SENSOR_NAMES)))
    mean[:, MODEL_SENSOR_NAMES.index("AccelerometerZ")] = -STANDARD_GRAVITY_MPS2
    std = np.full((length, len(MODEL_SENSOR_NAMES)), 0.5)
    return WalkCycle(commands, mean, std, period_s, {"source": "robot_side.walk.cycle.standing_cycle",
                                                     "length": length, "sway_rad": sway_rad})


def resolve_cycle(config: DaemonConfig) -> WalkCycle:
    """The walk cycle ``[walk] cycle`` names (see :class:`robot_side.config.WalkConfig`)."""
    name = config.walk.cycle
    if name == "standing":
        return standing_cycle(period_s=1.0 / config.loop.rate_hz)
    if name == "default":
        path = default_cycle_path()
        if not path.exists():
            log.warning("no shipped walk cycle at %s yet; using the synthetic standing sway", path)
            return standing_cycle(period_s=1.0 / config.loop.rate_hz)
        return load_cycle(path)
    return load_cycle(Path(name))


def default_cycle_path() -> Path:
    """The cycle shipped with the package (made by ``mrmc walk capture`` from its seed)."""
    return Path(__file__).with_name("default_cycle.npz")


# The folder that holds the robot_side package: paths such as robot_side/walk/default_cycle.npz
# (as the README writes them) resolve against it when they do not exist from the current folder.
_PACKAGE_PARENT = Path(__file__).resolve().parents[2]


def cycle_path_argument(text: str) -> Path:
    """A ``--cycle`` value: ``default`` (the shipped cycle), a path, or a package-relative path.

    ``robot_side/walk/default_cycle.npz`` then works from any folder, not only the repository root.
    """
    if text == "default":
        return default_cycle_path()
    path = Path(text)
    if not path.exists() and not path.is_absolute() and (_PACKAGE_PARENT / path).exists():
        return _PACKAGE_PARENT / path
    return path
