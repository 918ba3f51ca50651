"""The teacher's reaction delay, estimated from a session log, and corrections paired with what they answered.

Thesis chapter 8 names the teacher's reaction as a limit of learning from corrections: a person
answers what they saw a few hundred milliseconds ago, so a correction logged at tick t belongs to
the state at tick t - L, not to the state beside it. Fitting from the plain log teaches the robot
to correct late.

:func:`estimate_reaction_delay` finds L per session by cross-correlation: for every candidate lag
it regresses the received corrections on the state deviation L ticks earlier (the smoothed
AccX, AccY, AngleX, AngleY minus their per-phase normal, in units of its spread) and keeps the lag
that explains most of the corrections' variance. :func:`delay_compensated` then pairs each
correction with the state it answered, as a session log that every fitting path takes unchanged.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from robot_side.walk.cycle import WalkCycle
from tools.logs.walk_log import SENSOR_INDEX, WalkSessionLog

# The state a teacher watches and answers (the selection rule's sensors).
WATCHED_SENSORS: tuple[str, ...] = ("AccelerometerX", "AccelerometerY", "AngleX", "AngleY")
DEFAULT_MAX_LAG_S = 1.0
# Columns that describe the robot's state at a tick (shifted back by the delay); every other
# per-tick column belongs to the correction's own tick.
STATE_FIELDS: tuple[str, ...] = ("phase", "sensors_raw", "sensors_smoothed", "model_mean", "model_std")


class DelayEstimateError(ValueError):
    """A session the delay cannot be estimated from; the message says why."""


@dataclass(frozen=True)
class DelayEstimate:
    """One session's reaction delay.

    Attributes:
        lag_ticks: the estimated delay in control ticks.
        lag_s: the same in seconds (at the session's median tick period).
        explained_by_lag: (max_lag + 1,) share of the corrections' variance that the state
            deviation ``lag`` ticks earlier explains (the cross-correlation curve).
        corrections: how many ticks held a correction.
    """

    lag_ticks: int
    lag_s: float
    explained_by_lag: np.ndarray
    corrections: int


def state_deviation(log: WalkSessionLog, cycle: WalkCycle | None = None) -> np.ndarray:
    """(n, 4) the watched sensors' deviation from their per-phase normal, in units of its spread.

    The normal is the cycle's sensor model mu_s(t), sigma_s(t) if given, else the session's own
    per-phase median and MAD.
    """
    cols = [SENSOR_INDEX[s] for s in WATCHED_SENSORS]
    x = log.sensors_smoothed[:, cols]
    if cycle is not None:
        phase = np.clip(log.phase, 0, cycle.length - 1)
        mu = np.asarray(cycle.sensor_mean)[phase][:, cols]
        sd = np.asarray(cycle.sensor_std)[phase][:, cols]
    else:
        mu, sd = np.zeros_like(x), np.ones_like(x)
        for t in np.unique(log.phase):
            rows = log.phase == t
            med = np.median(x[rows], axis=0)
            mu[rows] = med
            sd[rows] = 1.4826 * np.median(np.abs(x[rows] - med), axis=0)
    return (x - mu) / np.maximum(sd, 1e-6)


def _explained(x: np.ndarray, y: np.ndarray) -> float:
    # Share of y's variance (all columns together) that a least-squares fit on [x, 1] explains.
    design = np.column_stack([x, np.ones(len(x))])
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    residual = y - design @ coef
    total = float(np.sum((y - y.mean(axis=0)) ** 2))
    return 0.0 if total <= 0.0 else 1.0 - float(np.sum(residual ** 2)) / total


def estimate_reaction_delay(log: WalkSessionLog, *, cycle: WalkCycle | None = None,
                            max_lag_s: float = DEFAULT_MAX_LAG_S, min_lag_s: float = 0.0) -> DelayEstimate:
    """The lag at which the state best explains the teacher's corrections (see the module docstring).

    Lags below ``min_lag_s`` are not considered: within that time the sensors may already show the
    correction's own consequence (the smoothing window, the plant's response), and a state that
    follows the correction explains it as well as the state that caused it.
    """
    if max_lag_s <= 0.0:
        raise DelayEstimateError(f"max_lag_s = {max_lag_s}: must be > 0")
    if not 0.0 <= min_lag_s < max_lag_s:
        raise DelayEstimateError(f"min_lag_s = {min_lag_s}: must be in [0, max_lag_s)")
    period_s = float(np.median(np.diff(log.time_s))) if len(log) > 1 else 0.02
    period_s = period_s if period_s > 0.0 else 0.02
    max_lag = int(round(max_lag_s / period_s))
    received = np.nan_to_num(log.received, nan=0.0)
    n_corrections = int(np.sum(np.any(received != 0.0, axis=1)))
    if n_corrections < 10 or len(log) < max_lag + 50:
        raise DelayEstimateError(f"{log.source}: {n_corrections} corrections in {len(log)} ticks; the delay "
                                 f"needs at least 10 corrections and {max_lag + 50} ticks")
    deviation = state_deviation(log, cycle)
    n = len(log)
    explained = np.array([_explained(deviation[: n - lag], received[lag:]) for lag in range(max_lag + 1)])
    first = int(round(min_lag_s / period_s))
    lag = first + int(np.argmax(explained[first:]))
    return DelayEstimate(lag_ticks=lag, lag_s=lag * period_s, explained_by_lag=explained, corrections=n_corrections)


def delay_compensated(log: WalkSessionLog, lag_ticks: int) -> WalkSessionLog:
    """The session with each tick's correction paired with the state ``lag_ticks`` earlier
    (the first ``lag_ticks`` corrections, whose state precedes the log, are dropped)."""
    lag = int(lag_ticks)
    if lag < 0:
        raise DelayEstimateError(f"lag_ticks = {lag}: must be >= 0")
    if lag == 0:
        return log
    n = len(log)
    if lag >= n:
        raise DelayEstimateError(f"{log.source}: a lag of {lag} ticks leaves nothing of {n} ticks")
    changes = {}
    for f in dataclasses.fields(log):
        value = getattr(log, f.name)
        if f.name in ("source", "space") or value is None:
            continue
        changes[f.name] = value[: n - lag] if f.name in STATE_FIELDS else value[lag:]
    return dataclasses.replace(log, source=f"{log.source} (paired {lag} ticks back)", **changes)
