"""Selecting demonstrations from a teaching session: an automatic, explainable rule plus manual ranges.

The thesis (4.5) kept 25,428 of ~83,000 recorded points by eye, "as good examples ... based on
the changes in the sensory readings towards the recovery of balance". The rule here makes that
judgement explicit, per tick, from the walk cycle's sensor model mu_s(t), sigma_s(t):

1. **Candidate** -- a correction sample: the teacher was intervening and a correction was
   received whose largest component is at least ``min_abs_correction`` (a teacher holding
   still sends zeros; those say "do nothing" and are not corrections of balance).
2. **Informative** -- at that tick the robot was out of balance or getting there: some watched
   sensor's smoothed reading was outside mu_s(t) +- K sigma_s(t), or its deviation
   d(t) = max_s |x_s - mu_s| / sigma_s was at least ``heading_fraction * K`` and had grown over
   the last ``trend_ticks`` ticks. Otherwise the correction was given during normal walking:
   the sensors cannot tell what it corrected, so it teaches nothing about recovery (removed
   as "in band").
3. **Good** -- an informative correction after which the smoothed sensors came back inside
   the band (every watched sensor within K sigma) within ``window_ticks`` ticks, and the robot
   did not fall in that window. An informative correction followed by no return is removed
   as "no return" (or "fell"); a window cut off by the end of the log counts as no return.

Defaults: K = 3 (the band of the thesis's anomaly gate), W = 25 ticks (0.5 s at 50 Hz: about a
third of a walk step, longer than the sensors' smoothing delay and short enough that the return
can be credited to this correction), sensors AccelerometerX/Y and AngleX/Y (the ones the daemon
logs bands for, and the ones the thesis's teacher watched: sways and tilts).

Manual ranges (seconds from the session start, inclusive) come after the rule: ``include``
adds every correction tick (intervening with a received correction, zero or not) in a range;
``exclude`` removes every tick in a range and wins over ``include``. The report counts what
each step kept or removed.

Where the sensor model comes from: the ``cycle`` given (mu, sigma per phase), or -- with
``cycle=None`` -- the model the daemon itself logged per tick (``WalkSessionLog.model_mean``),
which is exactly the band the robot ran against.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robot_side.walk.cycle import MODEL_SENSOR_NAMES, WalkCycle
from tools.logs.walk_log import SENSOR_INDEX, WalkSessionLog

DEFAULT_SENSORS: tuple[str, ...] = ("AccelerometerX", "AccelerometerY", "AngleX", "AngleY")
DEFAULT_K_SIGMA = 3.0
DEFAULT_WINDOW_TICKS = 25
DEFAULT_HEADING_FRACTION = 0.5
DEFAULT_TREND_TICKS = 3
DEFAULT_MIN_ABS_CORRECTION = 1e-6
# sigma below this is treated as this (a sensor the model says never moves).
_SIGMA_FLOOR = 1e-9

REPORT_ROWS: tuple[tuple[str, str], ...] = (
    ("total", "ticks recorded"),
    ("intervening", "teacher intervening"),
    ("candidates", "non-zero corrections (candidates)"),
    ("removed_in_band", "  rule removed: in band (normal walking)"),
    ("removed_no_return", "  rule removed: no return within window"),
    ("removed_fell", "  rule removed: fell within window"),
    ("rule_kept", "rule kept (good: back in band)"),
    ("manually_included", "manually included"),
    ("manually_excluded", "manually excluded"),
    ("final", "final selection"),
)


class SelectionError(ValueError):
    """Selection parameters or inputs that cannot be used; the message says which."""


@dataclass(frozen=True)
class Selection:
    """Which ticks of a session are demonstrations, and why.

    Attributes:
        mask: (n,) the final selection.
        report: counts per rule (``REPORT_ROWS`` keys) and the parameters used.
        candidate: (n,) non-zero correction samples.
        rule_kept: (n,) candidates the automatic rule kept.
        deviation: (n,) d(t) = max over the watched sensors of |x - mu| / sigma.
        returned_in_ticks: (n,) ticks until the sensors were back in band (-1: not within W).
    """

    mask: np.ndarray
    report: dict[str, Any]
    candidate: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    rule_kept: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    deviation: np.ndarray = field(default_factory=lambda: np.zeros(0))
    returned_in_ticks: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def table(self) -> str:
        """The report as an aligned text table."""
        width = max(len(label) for _, label in REPORT_ROWS)
        return "\n".join(f"{label:<{width}}  {self.report[key]:>8d}" for key, label in REPORT_ROWS)


def sensor_model(log: WalkSessionLog, cycle: WalkCycle | None) -> tuple[np.ndarray, np.ndarray]:
    """(mu (n,7), sigma (n,7)) at each tick: from the cycle by phase, or as the daemon logged it."""
    if cycle is not None:
        phase = np.mod(log.phase, cycle.length)
        return cycle.sensor_mean[phase], cycle.sensor_std[phase]
    if log.model_mean is None or log.model_std is None:
        raise SelectionError(f"{log.source}: no sensor model: the log has no bands and no cycle was given")
    return log.model_mean, log.model_std


def deviation_sigma(log: WalkSessionLog, cycle: WalkCycle | None,
                    sensors: Sequence[str] = DEFAULT_SENSORS) -> np.ndarray:
    """(n, S) |x_s - mu_s(t)| / sigma_s(t) of the smoothed readings, per watched sensor."""
    unknown = [s for s in sensors if s not in SENSOR_INDEX]
    if unknown or not sensors:
        raise SelectionError(f"sensors {list(sensors)}: choose from {MODEL_SENSOR_NAMES}")
    cols = [SENSOR_INDEX[s] for s in sensors]
    mu, sigma = sensor_model(log, cycle)
    mu, sigma = mu[:, cols], sigma[:, cols]
    if np.isnan(mu).any() or np.isnan(sigma).any():
        missing = [s for s, bad in zip(sensors, np.isnan(mu).any(axis=0) | np.isnan(sigma).any(axis=0)) if bad]
        raise SelectionError(f"{log.source}: no sensor model for {missing} in the log; pass a cycle")
    return np.abs(log.sensors_smoothed[:, cols] - mu) / np.maximum(sigma, _SIGMA_FLOOR)


def _time_mask(log: WalkSessionLog, ranges: Sequence[tuple[float, float]], what: str) -> np.ndarray:
    mask = np.zeros(len(log), dtype=bool)
    # time_s already counts from the session's first tick (also when a damaged file lost it).
    t = log.time_s
    for r in ranges:
        t0, t1 = (float(v) for v in r)
        if not t1 >= t0:
            raise SelectionError(f"{what} range {t0}:{t1}: the end must not be before the start")
        mask |= (t >= t0) & (t <= t1)
    return mask


def _first_return(inside: np.ndarray, window: int) -> np.ndarray:
    """(n,) for each tick i, the smallest k in 1..window with inside[i + k]; -1 if none."""
    n = inside.shape[0]
    out = np.full(n, -1, dtype=np.int64)
    # Index of the next inside tick strictly after i, by a reverse scan (O(n)).
    nxt = np.full(n + 1, n + window + 1, dtype=np.int64)
    for i in range(n - 1, -1, -1):
        nxt[i] = i if inside[i] else nxt[i + 1]
    after = nxt[1:]  # next inside index >= i + 1
    k = after - np.arange(n)
    ok = k <= window
    out[ok] = k[ok]
    return out


def select(
    log: WalkSessionLog,
    cycle: WalkCycle | None = None,
    *,
    k_sigma: float = DEFAULT_K_SIGMA,
    window_ticks: int = DEFAULT_WINDOW_TICKS,
    sensors: Sequence[str] = DEFAULT_SENSORS,
    heading_fraction: float = DEFAULT_HEADING_FRACTION,
    trend_ticks: int = DEFAULT_TREND_TICKS,
    min_abs_correction: float = DEFAULT_MIN_ABS_CORRECTION,
    include: Sequence[tuple[float, float]] = (),
    exclude: Sequence[tuple[float, float]] = (),
    use_rule: bool = True,
) -> Selection:
    """Select the good demonstrations of one session (see the module docstring for the rule).

    Args:
        log: the session (one contiguous recording; concatenated sessions are fine as long as
            each kept its own ``time_s`` -- ranges then apply to every session's own clock).
        cycle: the walk cycle's sensor model; None uses the model logged by the daemon.
        k_sigma: K of the band mu +- K sigma.
        window_ticks: W, how soon after a correction the sensors must be back in band.
        sensors: the watched sensors (``MODEL_SENSOR_NAMES`` names).
        heading_fraction: "heading out" starts at this fraction of K, with a growing deviation.
        trend_ticks: the deviation must have grown over this many ticks to count as heading out.
        min_abs_correction: a correction smaller than this in every component is "no correction".
        include: (t0_s, t1_s) ranges whose correction ticks are added whatever the rule says.
        exclude: (t0_s, t1_s) ranges removed whatever the rule and ``include`` say.
        use_rule: False keeps every candidate (``mrmc fit --no-select``); ranges still apply.
    """
    if not k_sigma > 0:
        raise SelectionError(f"k_sigma must be > 0, got {k_sigma}")
    if int(window_ticks) < 1:
        raise SelectionError(f"window_ticks must be >= 1, got {window_ticks}")
    if not 0 <= heading_fraction <= 1:
        raise SelectionError(f"heading_fraction must be in 0..1, got {heading_fraction}")
    if int(trend_ticks) < 1:
        raise SelectionError(f"trend_ticks must be >= 1, got {trend_ticks}")
    n = len(log)
    window, trend = int(window_ticks), int(trend_ticks)
    has = log.has_correction
    magnitude = np.where(has[:, None], np.abs(np.nan_to_num(log.received)), 0.0).max(axis=1) if n else np.zeros(0)
    correction_tick = log.intervening & has
    candidate = correction_tick & (magnitude >= min_abs_correction)

    if use_rule and n:
        z = deviation_sigma(log, cycle, sensors)
        d = z.max(axis=1)
        inside = d <= k_sigma
        earlier = np.concatenate([np.full(trend, np.inf), d[:-trend]])[:n]
        heading_out = (d >= heading_fraction * k_sigma) & (d > earlier)
        informative = ~inside | heading_out
        returned = _first_return(inside, window)
        fell = np.zeros(n, dtype=bool)
        if log.fallen is not None:
            # A fall within (i, i + W]: the next fallen tick after i is within the window.
            fall_in = _first_return(log.fallen, window)
            fell = fall_in >= 0
        good = candidate & informative & (returned >= 0) & ~fell
        removed_in_band = candidate & ~informative
        removed_fell = candidate & informative & fell
        removed_no_return = candidate & informative & ~fell & (returned < 0)
    else:
        d = np.full(n, np.nan)
        returned = np.full(n, -1, dtype=np.int64)
        good = candidate.copy()
        removed_in_band = removed_fell = removed_no_return = np.zeros(n, dtype=bool)

    inc = _time_mask(log, include, "include") & correction_tick
    exc = _time_mask(log, exclude, "exclude")
    after_include = good | inc
    final = after_include & ~exc
    report: dict[str, Any] = {
        "total": n,
        "intervening": int(log.intervening.sum()),
        "candidates": int(candidate.sum()),
        "removed_in_band": int(removed_in_band.sum()),
        "removed_no_return": int(removed_no_return.sum()),
        "removed_fell": int(removed_fell.sum()),
        "rule_kept": int(good.sum()),
        "manually_included": int((inc & ~good).sum()),
        "manually_excluded": int((after_include & exc).sum()),
        "final": int(final.sum()),
        "parameters": {
            "rule": "back_in_band" if use_rule else "none",
            "k_sigma": float(k_sigma), "window_ticks": window, "sensors": list(sensors),
            "heading_fraction": float(heading_fraction), "trend_ticks": trend,
            "min_abs_correction": float(min_abs_correction),
            "sensor_model": "cycle" if cycle is not None else "logged",
            "include_s": [[float(a), float(b)] for a, b in include],
            "exclude_s": [[float(a), float(b)] for a, b in exclude],
        },
    }
    return Selection(final, report, candidate, good, d, returned)


def parse_range(text: str) -> tuple[float, float]:
    """"T0:T1" in seconds -> (t0, t1); raises SelectionError naming the text."""
    try:
        a, b = text.split(":")
        t0, t1 = float(a), float(b)
    except ValueError as exc:
        raise SelectionError(f"time range {text!r} is not T0:T1 in seconds") from exc
    if t1 < t0:
        raise SelectionError(f"time range {text!r}: the end is before the start")
    return t0, t1
