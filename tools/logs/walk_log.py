"""A walk session's per-tick arrays, read back from the daemon's .rrd (or built in-process).

``read_walk_log(path)`` turns the entities of ``robot_side/recording/logger.py`` into one
:class:`WalkSessionLog`: one row per tick ("frame") that the file still holds in full. A tick
counts as intact when its timing, phase, raw and smoothed sensors, applied correction and
flags were all read back, and -- when the flags say a fresh sample existed -- its received
correction too (otherwise "no correction" and "a lost row" could not be told apart). A
truncated or damaged file yields every intact frame and one warning naming the file and how
many frames were recovered; a file that is not an .rrd raises ``NotAnRrdError``.

"No correction" is NaN in ``received`` (the daemon logs no row), never 0: a teacher holding
still sends zeros, and that is a demonstration too.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robot_side.endpoints.protocol import v2_accelerometer_counts
from robot_side.recording.npz_record import NpzRecordError, read_npz_record
from robot_side.recording.logger import BAND_SENSORS, COUNTER_SERIES, FLAG_SERIES, TickFrame, TickLogger
from robot_side.link.vocabulary import MODEL_SENSOR_NAMES, signal_names, space_of_signals
from tools.logs.reader import NotAnRrdError, ScalarTables, Series, read_scalar_tables

log = logging.getLogger(__name__)

__all__ = [
    "COUNTER_NAMES",
    "FLAG_NAMES",
    "SENSOR_INDEX",
    "WALK_ENTITIES",
    "NotAnRrdError",
    "WalkLogError",
    "WalkSessionLog",
    "concat",
    "load_npz",
    "read_walk_log",
    "save_npz",
]

SENSOR_INDEX = {name: i for i, name in enumerate(MODEL_SENSOR_NAMES)}
# The logger's series names of robot/flags and robot/intake/counters (robot_side.recording.logger).
FLAG_NAMES = FLAG_SERIES
COUNTER_NAMES = COUNTER_SERIES
NPZ_FORMAT = "mrmc.walk_session_log"
NPZ_VERSION = 1

# Entities a frame needs in full to count as intact.
_REQUIRED = ("robot/timing", "robot/walk/phase", "robot/sensors/raw", "robot/sensors/smoothed",
             "robot/correction/applied", "robot/flags")
_BANDS = tuple(f"robot/sensors/band/{name}" for name in BAND_SENSORS)
_OPTIONAL = ("robot/correction/received", "robot/intake/sample_age_ms", "robot/intake/counters", "robot/lease",
             *_BANDS)


class WalkLogError(ValueError):
    """A session log that cannot be used; the message names the file and what is wrong."""


@dataclass(frozen=True)
class WalkSessionLog:
    """One walk session, one row per control tick.

    Attributes:
        source: where it came from (the .rrd path, or a free text such as "episode seed 3").
        tick: (n,) int64 tick index.
        time_s: (n,) seconds since the session's first tick (robot's monotonic clock).
        phase: (n,) walk-cycle phase t of each tick.
        sensors_raw: (n, 7) sensors as read, ``MODEL_SENSOR_NAMES`` order (m/s^2, rad/s, rad).
        sensors_smoothed: (n, 7) running mean (window 5) of the same.
        received: (n, 4) the fresh correction as received; NaN rows where there was none.
        intervening: (n,) the teacher was intervening (fresh and deadman held).
        applied: (n, 4) the correction signals applied this tick (zeros when none).
        space: "joint" (C_roll/pitch left/right, rad) or "task" (C_x/y left/right, m).
        period_ms: (n,) the measured tick period.
        sample_age_ms: (n,) age of the newest teacher sample; NaN before the first one.
        fresh: (n,) a fresh sample existed (None: unknown, e.g. built in-process).
        fallen: (n,) the daemon's fall detector had fired.
        policy: (n,) the applied correction came from the autonomous policy.
        counters: (n, 5) intake totals ``COUNTER_NAMES`` (None: unknown).
        model_mean: (n, 7) the sensor model mu_s(t) the daemon used at each tick, NaN for
            sensors it did not log a band for (it logs AccX/Y, AngleX/Y); None: unknown.
        model_std: (n, 7) sigma_s(t) likewise.
        period_error_ms: (n,) measured minus nominal period, as the daemon's pacer logged it.
        teacher_id: (n,) the sender holding the control lease at each tick (the teacher whose
            correction could apply), NaN when nobody held it; None: unknown (an older log).
    """

    source: str
    tick: np.ndarray
    time_s: np.ndarray
    phase: np.ndarray
    sensors_raw: np.ndarray
    sensors_smoothed: np.ndarray
    received: np.ndarray
    intervening: np.ndarray
    applied: np.ndarray
    space: str = "joint"
    period_ms: np.ndarray | None = None
    sample_age_ms: np.ndarray | None = None
    fresh: np.ndarray | None = None
    fallen: np.ndarray | None = None
    policy: np.ndarray | None = None
    counters: np.ndarray | None = None
    model_mean: np.ndarray | None = None
    model_std: np.ndarray | None = None
    period_error_ms: np.ndarray | None = None
    teacher_id: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = int(np.asarray(self.tick).shape[0])
        set_ = object.__setattr__
        set_(self, "tick", np.asarray(self.tick, dtype=np.int64))
        set_(self, "time_s", np.asarray(self.time_s, dtype=float))
        set_(self, "phase", np.asarray(self.phase, dtype=np.int64))
        set_(self, "intervening", np.asarray(self.intervening, dtype=bool))
        for name in ("sensors_raw", "sensors_smoothed", "received", "applied"):
            set_(self, name, np.asarray(getattr(self, name), dtype=float))
        # Optional per-tick columns default to "unknown" in a shape every user can index.
        if self.period_ms is None:
            set_(self, "period_ms", np.full(n, np.nan))
        if self.sample_age_ms is None:
            set_(self, "sample_age_ms", np.full(n, np.nan))
        for name in ("period_ms", "sample_age_ms"):
            set_(self, name, np.asarray(getattr(self, name), dtype=float))
        for name in ("fresh", "fallen", "policy"):
            if getattr(self, name) is not None:
                set_(self, name, np.asarray(getattr(self, name), dtype=bool))
        for name in ("counters", "model_mean", "model_std", "period_error_ms", "teacher_id"):
            if getattr(self, name) is not None:
                set_(self, name, np.asarray(getattr(self, name), dtype=float))
        if self.space not in ("joint", "task"):
            raise WalkLogError(f"{self.source}: space {self.space!r} is not 'joint' or 'task'")
        shapes = {"time_s": (n,), "phase": (n,), "intervening": (n,), "period_ms": (n,), "sample_age_ms": (n,),
                  "sensors_raw": (n, len(MODEL_SENSOR_NAMES)), "sensors_smoothed": (n, len(MODEL_SENSOR_NAMES)),
                  "received": (n, 4), "applied": (n, 4), "fresh": (n,), "fallen": (n,), "policy": (n,),
                  "counters": (n, len(COUNTER_NAMES)), "model_mean": (n, len(MODEL_SENSOR_NAMES)),
                  "model_std": (n, len(MODEL_SENSOR_NAMES)), "period_error_ms": (n,), "teacher_id": (n,)}
        for name, shape in shapes.items():
            value = getattr(self, name)
            if value is not None and value.shape != shape:
                raise WalkLogError(f"{self.source}: {name} has shape {value.shape}, expected {shape}")

    def __len__(self) -> int:
        return int(self.tick.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0]) if len(self) else 0.0

    @property
    def has_correction(self) -> np.ndarray:
        """(n,) a correction was received at that tick (a row, possibly of zeros)."""
        return ~np.isnan(self.received).any(axis=1)

    @property
    def signal_names(self) -> tuple[str, ...]:
        return signal_names(self.space)

    @property
    def nominal_period_ms(self) -> float | None:
        """The loop's nominal period: measured minus error, as the pacer logged them (None: unknown)."""
        if self.period_error_ms is None:
            return None
        nominal = self.period_ms - self.period_error_ms
        nominal = nominal[np.isfinite(nominal)]
        return float(np.median(nominal)) if nominal.size else None

    def sensor(self, name: str, *, smoothed: bool = True) -> np.ndarray:
        """(n,) one sensor by its ``MODEL_SENSOR_NAMES`` name."""
        return (self.sensors_smoothed if smoothed else self.sensors_raw)[:, SENSOR_INDEX[name]]

    def acc_counts(self, *, smoothed: bool = True) -> np.ndarray:
        """(n, 2) AccelerometerX, AccelerometerY on the Nao V2 integer scale (-128..127)."""
        s = self.sensors_smoothed if smoothed else self.sensors_raw
        acc = s[:, [SENSOR_INDEX["AccelerometerX"], SENSOR_INDEX["AccelerometerY"]]]
        return v2_accelerometer_counts(acc)

    def slice(self, mask_or_slice: np.ndarray | slice) -> WalkSessionLog:
        """The rows selected by a boolean mask, index array or slice."""
        changes = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                changes[f.name] = v[mask_or_slice]
        return dataclasses.replace(self, **changes)


_ARRAY_FIELDS = tuple(f.name for f in dataclasses.fields(WalkSessionLog) if f.name not in ("source", "space"))


def concat(logs: Sequence[WalkSessionLog]) -> WalkSessionLog:
    """One log of several sessions, in order. Ticks and times keep each session's own values
    (so a tick index is only unique together with ``source``); sources are joined by ' + '.
    Optional columns stay only when every log has them."""
    if not logs:
        raise WalkLogError("concat of no session logs")
    spaces = {lg.space for lg in logs}
    if len(spaces) > 1:
        raise WalkLogError(f"cannot concat sessions of different correction spaces: {sorted(spaces)}")
    arrays = {}
    for name in _ARRAY_FIELDS:
        parts = [getattr(lg, name) for lg in logs]
        arrays[name] = None if any(p is None for p in parts) else np.concatenate(parts)
    return WalkSessionLog(source=" + ".join(lg.source for lg in logs), space=logs[0].space, **arrays)


def save_npz(log_: WalkSessionLog, path: str | Path) -> Path:
    path = Path(path)
    meta = {"format": NPZ_FORMAT, "version": NPZ_VERSION, "source": log_.source, "space": log_.space,
            "sensor_names": list(MODEL_SENSOR_NAMES)}
    arrays = {name: getattr(log_, name) for name in _ARRAY_FIELDS if getattr(log_, name) is not None}
    with path.open("wb") as fh:
        np.savez_compressed(fh, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8), **arrays)
    return path


def load_npz(path: str | Path) -> WalkSessionLog:
    path = Path(path)
    try:
        meta, arrays = read_npz_record(path)
    except NpzRecordError as exc:
        raise WalkLogError(f"{path}: not a walk session log: {exc}") from exc
    if meta.get("format") != NPZ_FORMAT or meta.get("version") != NPZ_VERSION:
        raise WalkLogError(f"{path}: format {meta.get('format')!r} v{meta.get('version')} is not "
                           f"{NPZ_FORMAT!r} v{NPZ_VERSION}")
    if tuple(meta.get("sensor_names", ())) != MODEL_SENSOR_NAMES:
        raise WalkLogError(f"{path}: sensor names differ from {MODEL_SENSOR_NAMES}")
    return WalkSessionLog(source=meta["source"], space=meta["space"], **arrays)


def rows_at(series, ticks: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    """(present (n,), values (n, width) NaN where absent) of a series at the given ticks."""
    out = np.full((ticks.shape[0], width), np.nan)
    present = np.zeros(ticks.shape[0], dtype=bool)
    if series is None or len(series) == 0:
        return present, out
    idx, vals = series.index, series.values
    # The last row wins where a tick appears twice (it cannot in a daemon log; be defined anyway).
    _, last = np.unique(idx[::-1], return_index=True)
    keep = len(idx) - 1 - last
    idx, vals = idx[keep], vals[keep]
    pos = np.searchsorted(idx, ticks)
    pos = np.clip(pos, 0, len(idx) - 1)
    present = idx[pos] == ticks
    w = min(width, vals.shape[1])
    out[present, :w] = vals[pos[present], :w]
    return present, out


# Every entity read_walk_log reads.
WALK_ENTITIES = frozenset(_REQUIRED) | frozenset(_OPTIONAL)


def read_walk_log(path: str | Path, *, tables: ScalarTables | None = None) -> WalkSessionLog:
    """The per-tick arrays of a daemon's .rrd; every intact frame of a damaged one (with a warning).

    ``tables``: the file's tables already read (with at least :data:`WALK_ENTITIES`), for a
    caller that needs more entities of the same file than the walk log holds.

    Raises:
        NotAnRrdError: not an .rrd file.
        WalkLogError: an .rrd without the daemon's walk entities.
        FileNotFoundError: no such file.
    """
    path = Path(path)
    if tables is None:
        tables = read_scalar_tables(path, entities=set(WALK_ENTITIES))
    on_tick = {e: per.get("tick") for e, per in tables.series.items()}
    on_time = tables.series.get("robot/timing", {}).get("time")
    missing = [e for e in _REQUIRED if on_tick.get(e) is None]
    if missing and not tables.recovery.damaged:
        raise WalkLogError(f"{path}: not a walk session log: no {', '.join(missing)} on the 'tick' timeline")
    all_ticks = np.unique(np.concatenate([s.index for s in on_tick.values() if s is not None] or [np.zeros(0, np.int64)]))
    widths = {"robot/timing": 4, "robot/walk/phase": 1, "robot/sensors/raw": len(MODEL_SENSOR_NAMES),
              "robot/sensors/smoothed": len(MODEL_SENSOR_NAMES), "robot/correction/applied": 4,
              "robot/flags": len(FLAG_NAMES), "robot/correction/received": 4, "robot/intake/sample_age_ms": 1,
              "robot/intake/counters": len(COUNTER_NAMES), "robot/lease": 1, **{b: 4 for b in _BANDS}}
    rows = {e: rows_at(on_tick.get(e), all_ticks, w) for e, w in widths.items()}
    intact = np.ones(all_ticks.shape[0], dtype=bool)
    for e in _REQUIRED:
        intact &= rows[e][0]  # a row exists (its values may be NaN: the first tick has no period)
    flags = rows["robot/flags"][1]
    fresh_flag = np.nan_to_num(flags[:, FLAG_NAMES.index("fresh")]) > 0.5
    intact &= ~fresh_flag | rows["robot/correction/received"][0]
    n_all, n_ok = int(all_ticks.shape[0]), int(intact.sum())
    if tables.recovery.damaged:
        log.warning("%s", tables.recovery.note(n_ok, n_all))
    elif n_ok < n_all:
        log.warning("%s: %d of %d ticks lack some of their rows and are left out", path, n_all - n_ok, n_all)
    if n_ok == 0 and missing:
        raise WalkLogError(f"{path}: no intact walk frame could be recovered ({'; '.join(tables.recovery.problems)})")
    ticks = all_ticks[intact]
    pick = {e: v[intact] for e, (_, v) in rows.items()}
    time_s = np.full(ticks.shape[0], np.nan)
    timing_ticks = on_tick["robot/timing"].index if on_tick.get("robot/timing") is not None else None
    if on_time is not None and timing_ticks is not None and len(on_time) == len(timing_ticks):
        # The same rows on both timelines; both grow with the tick, so sorted orders agree.
        ns = Series(timing_ticks, on_time.index.astype(float).reshape(-1, 1))
        time_s = rows_at(ns, ticks, 1)[1][:, 0] / 1e9
    period_ms = pick["robot/timing"][:, 0]
    if np.isnan(time_s).any():
        # Fall back to the measured periods (a lost time column must not lose the frames).
        time_s = np.concatenate([[0.0], np.cumsum(np.nan_to_num(period_ms[1:])) / 1e3]) if len(ticks) else time_s
    # The space from the applied correction's series names (a recording without them: joint).
    space = space_of_signals(tables.names.get("robot/correction/applied", ())) or "joint"
    f = pick["robot/flags"] > 0.5
    model_mean = np.full((len(ticks), len(MODEL_SENSOR_NAMES)), np.nan)
    model_std = np.full_like(model_mean, np.nan)
    for name, entity in zip(BAND_SENSORS, _BANDS):
        band = pick[entity]  # [smoothed, mu, mu - sigma, mu + sigma]
        model_mean[:, SENSOR_INDEX[name]] = band[:, 1]
        model_std[:, SENSOR_INDEX[name]] = (band[:, 3] - band[:, 2]) / 2.0
    return WalkSessionLog(
        source=str(path),
        tick=ticks,
        time_s=time_s,
        phase=np.rint(pick["robot/walk/phase"][:, 0]).astype(np.int64),
        sensors_raw=pick["robot/sensors/raw"],
        sensors_smoothed=pick["robot/sensors/smoothed"],
        received=pick["robot/correction/received"],
        intervening=f[:, FLAG_NAMES.index("intervening")],
        applied=pick["robot/correction/applied"],
        space=space,
        period_ms=period_ms,
        sample_age_ms=pick["robot/intake/sample_age_ms"][:, 0],
        fresh=f[:, FLAG_NAMES.index("fresh")],
        fallen=f[:, FLAG_NAMES.index("fallen")],
        policy=f[:, FLAG_NAMES.index("policy")],
        counters=pick["robot/intake/counters"],
        model_mean=model_mean,
        model_std=model_std,
        period_error_ms=pick["robot/timing"][:, 1],
        # -1 on the wire of the log means "no holder".
        teacher_id=(np.where(pick["robot/lease"][:, 0] < 0, np.nan, pick["robot/lease"][:, 0])
                    if on_tick.get("robot/lease") is not None else None),
    )


def write_walk_rrd(log_: WalkSessionLog, path: str | Path, *, recording_name: str | None = None) -> Path:
    """Write a session log as the daemon would record it (``robot_side.recording.logger.TickLogger``).

    For in-process sessions (fast episodes) that should be reviewed or fitted like recorded
    ones. Columns the log does not hold are written as the daemon writes "nothing": zeros for
    the joint vectors, no received row where ``received`` is NaN, no sample-age row where it
    is NaN; the sensor model is ``model_mean``/``model_std`` (zeros/ones where unknown).
    """
    from robot_side.config import LogConfig
    from robot_side.nao_model.body import BODY_JOINT_NAMES

    n, n_j = len(log_), len(BODY_JOINT_NAMES)
    zeros_j = np.zeros(n_j)
    has = log_.has_correction
    mu = np.zeros((n, 7)) if log_.model_mean is None else np.nan_to_num(log_.model_mean, nan=0.0)
    sd = np.ones((n, 7)) if log_.model_std is None else np.nan_to_num(log_.model_std, nan=1.0)
    fresh = has if log_.fresh is None else log_.fresh
    fallen = np.zeros(n, dtype=bool) if log_.fallen is None else log_.fallen
    policy = np.zeros(n, dtype=bool) if log_.policy is None else log_.policy
    counters = np.zeros((n, 5)) if log_.counters is None else np.nan_to_num(log_.counters)
    t_ns = np.rint((log_.time_s - (log_.time_s[0] if n else 0.0)) * 1e9).astype(np.int64)
    # No 3D body: the log holds no measured joints, and a body of zeros would be made up.
    with TickLogger(LogConfig(body=False), record_path=path, correction_space=log_.space,
                    recording_name=recording_name) as logger:
        for i in range(n):
            received = log_.received[i] if has[i] else None
            age = log_.sample_age_ms[i]
            logger.log_frame(TickFrame(
                tick=int(log_.tick[i]), t_mono_ns=int(t_ns[i]), period_ms=float(log_.period_ms[i]),
                period_error_ms=float(log_.period_ms[i]) - 20.0, tick_work_ms=0.0, logging_ms=0.0,
                walk_phase=int(log_.phase[i]), sensors_raw=log_.sensors_raw[i],
                sensors_smoothed=log_.sensors_smoothed[i], sensor_mean=mu[i], sensor_std=sd[i],
                model_action=zeros_j, command=zeros_j, measured_joints=zeros_j, received_values=received,
                scaled_values=received, applied_correction=log_.applied[i], joint_deltas=zeros_j,
                received=bool(has[i]), fresh=bool(fresh[i]), deadman=bool(log_.intervening[i]),
                intervening=bool(log_.intervening[i]), applied=bool(np.any(log_.applied[i] != 0)),
                fallen=bool(fallen[i]), counters=tuple(int(c) for c in counters[i]),
                sample_age_ms=None if np.isnan(age) else float(age), policy_applied=bool(policy[i])))
    return Path(path)
