"""Fitting a walk correction policy from session logs: the library behind ``mrmc fit``.

The selected demonstrations of the sessions (``tools.logs.selection``), the fit of a
``robot_side.walk.policies`` policy with its provenance, the append-only demonstration database
and the teacher's reaction-delay compensation (``tools.logs.teacher_delay``). The command and its
options are ``tools.fit.cli``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.walk.cycle import (
    MODEL_SENSOR_NAMES,
    WalkCycle,
    load_cycle,
)
from tools.logs.selection import (
    DEFAULT_K_SIGMA,
    DEFAULT_WINDOW_TICKS,
    SelectionError,
    parse_range,
    select,
)
from tools.logs.walk_log import WalkSessionLog

log = logging.getLogger("mrmc.fit")

METHODS: tuple[str, ...] = ("linear", "nf", "lwr")
# The correction space each data-driven method learns in.
METHOD_SPACE = {"nf": "joint", "lwr": "task"}
DATABASE_STATE_NAMES: tuple[str, ...] = ("phase", *MODEL_SENSOR_NAMES)


class FitError(ValueError):
    """Sessions or options a policy cannot be fitted from; the message says which and why."""


@dataclass(frozen=True)
class Demonstrations:
    """The selected demonstrations of all sessions, as the fit receives them."""

    phases: np.ndarray  # (N,)
    smoothed: np.ndarray  # (N, 7)
    corrections: np.ndarray  # (N, 4) as received
    session: np.ndarray  # (N,) index into the sessions
    tick: np.ndarray  # (N,)
    time_s: np.ndarray  # (N,)

    def __len__(self) -> int:
        return int(self.phases.shape[0])


@dataclass(frozen=True)
class FitResult:
    policy: Any  # robot_side.mc.CorrectionPolicy
    provenance: dict[str, Any]
    demonstrations: Demonstrations
    selections: list[Any] = field(default_factory=list)


def parse_session_range(text: str) -> tuple[int | None, tuple[float, float]]:
    """``"T0:T1"`` -> (None, range) for every session; ``"I@T0:T1"`` -> (I, range)."""
    if "@" in text:
        head, rest = text.split("@", 1)
        try:
            index = int(head)
        except ValueError as exc:
            raise SelectionError(f"time range {text!r}: {head!r} is not a session index") from exc
        return index, parse_range(rest)
    return None, parse_range(text)


def _ranges_for(ranges: Sequence[tuple[int | None, tuple[float, float]]], index: int) -> list[tuple[float, float]]:
    return [r for i, r in ranges if i is None or i == index]


def collect_demonstrations(logs: Sequence[WalkSessionLog], *, cycle: WalkCycle | None = None,
                           use_selection: bool = True, k_sigma: float = DEFAULT_K_SIGMA,
                           window_ticks: int = DEFAULT_WINDOW_TICKS,
                           include: Sequence[tuple[int | None, tuple[float, float]]] = (),
                           exclude: Sequence[tuple[int | None, tuple[float, float]]] = ()) -> tuple[Demonstrations, list]:
    """Select in each session and stack the selected ticks (only ticks with a received correction)."""
    for i, _ in [*include, *exclude]:
        if i is not None and not 0 <= i < len(logs):
            raise FitError(f"time range for session {i}: there are {len(logs)} sessions (0..{len(logs) - 1})")
    parts, selections = [], []
    for i, lg in enumerate(logs):
        sel = select(lg, cycle, k_sigma=k_sigma, window_ticks=window_ticks, use_rule=use_selection,
                     include=_ranges_for(include, i), exclude=_ranges_for(exclude, i))
        selections.append(sel)
        m = sel.mask & lg.has_correction
        parts.append((lg.phase[m], lg.sensors_smoothed[m], lg.received[m], np.full(int(m.sum()), i),
                      lg.tick[m], lg.time_s[m]))
    cat = [np.concatenate([p[k] for p in parts]) if parts else np.zeros(0) for k in range(6)]
    smoothed = cat[1].reshape(-1, len(MODEL_SENSOR_NAMES))
    demos = Demonstrations(cat[0].astype(np.int64), smoothed, cat[2].reshape(-1, 4), cat[3].astype(np.int64),
                           cat[4].astype(np.int64), cat[5].astype(float))
    return demos, selections


def nothing_to_fit(logs: Sequence[WalkSessionLog], selections: Sequence[Any], *, use_selection: bool,
                   excluded: bool) -> str:
    """Why no demonstration is left, and only the options that could change that.

    A session without a single correction cannot be helped by selection options; a policy
    fitted from nothing is refused whatever the method (even the hand-tuned linear coupling,
    whose file would otherwise claim sessions that taught it nothing).
    """
    where = f"the session {logs[0].source}" if len(logs) == 1 else f"the {len(logs)} sessions"
    total = {key: sum(int(sel.report[key]) for sel in selections)
             for key in ("intervening", "candidates", "removed_in_band", "removed_no_return", "removed_fell",
                         "manually_excluded")}
    if total["candidates"] == 0:
        return (f"0 corrections in {where} ({total['intervening']} ticks with the teacher intervening, none with a "
                f"non-zero correction): nothing to fit a policy from; record a session in which the teacher corrects")
    hints = []
    if use_selection and total["removed_in_band"] + total["removed_no_return"] + total["removed_fell"]:
        hints.append("--no-select (keep every correction)")
        if total["removed_no_return"]:
            hints.append("a larger --window-ticks")
        if total["removed_in_band"]:
            hints.append("a smaller --k-sigma")
        hints.append("--include T0:T1 for the ranges you trust")
    if excluded and total["manually_excluded"]:
        hints.append("fewer --exclude ranges")
    removed = (f"the rule removed {total['removed_in_band']} in the sensor band, {total['removed_no_return']} "
               f"not back in the band within the window, {total['removed_fell']} before a fall"
               if use_selection else "no rule")
    return (f"no demonstrations left: {total['candidates']} corrections in {where}; {removed}; "
            f"--exclude removed {total['manually_excluded']}" + (f" (try {', '.join(hints)})" if hints else ""))


def cycle_length_of(logs: Sequence[WalkSessionLog], cycle: WalkCycle | None) -> int:
    """T: the cycle's; else one more than the largest phase, if some session's phase wrapped
    around (then it ran whole cycles); else the shipped default cycle's length (the daemon's
    default), with a warning -- a session that fell in its first cycle does not show T."""
    if cycle is not None:
        return cycle.length
    runs = [lg for lg in logs if len(lg)]
    if not runs:
        raise FitError("the sessions hold no ticks")
    largest = int(max(int(lg.phase.max()) for lg in runs)) + 1
    if any(np.any(np.diff(lg.phase) < 0) for lg in runs):
        return largest
    from robot_side.walk.cycle import default_cycle_path

    default = load_cycle(default_cycle_path()).length
    t_len = max(default, largest)
    log.warning("no session completed a walk cycle; assuming T = %d (the default cycle's); pass --cycle", t_len)
    return t_len


def fit_policy(logs: Sequence[WalkSessionLog], method: str, *, cycle: WalkCycle | None = None,
               use_selection: bool = True, k_sigma: float = DEFAULT_K_SIGMA,
               window_ticks: int = DEFAULT_WINDOW_TICKS,
               include: Sequence[tuple[int | None, tuple[float, float]]] = (),
               exclude: Sequence[tuple[int | None, tuple[float, float]]] = (),
               cycle_path: str | None = None, lwr_bandwidth: float = 1.0, nf_min_points: int = 3) -> FitResult:
    """Select, fit and describe a policy from in-memory session logs (the library form of ``mrmc fit``).

    ``lwr_bandwidth`` is the LWR kernel's bandwidth (Mahalanobis units); ``nf_min_points`` the
    normal fit's fewest corrections for a populated bin.
    """
    from robot_side.walk.policies import (
        NF_STATE,
        fit_lwr,
        fit_normal_fit,
        hand_tuned_linear,
        walk_state_matrix,
    )

    if method not in METHODS:
        raise FitError(f"method {method!r} is not one of {METHODS}")
    if not logs:
        raise FitError("no sessions to fit from")
    spaces = {lg.space for lg in logs}
    wanted = METHOD_SPACE.get(method)
    if wanted is not None and spaces != {wanted}:
        raise FitError(f"method {method!r} learns {wanted}-space corrections; the sessions are "
                       f"{', '.join(f'{lg.source}: {lg.space}' for lg in logs)}")
    demos, selections = collect_demonstrations(logs, cycle=cycle, use_selection=use_selection, k_sigma=k_sigma,
                                               window_ticks=window_ticks, include=include, exclude=exclude)
    if len(demos) == 0:
        raise FitError(nothing_to_fit(logs, selections, use_selection=use_selection, excluded=bool(exclude)))
    t_len = cycle_length_of(logs, cycle)
    t0 = time.perf_counter()
    # As robot_side.walk.policies.fit_walk_policy, with the methods' parameters passed through.
    if method == "linear":
        policy = hand_tuned_linear()
    else:
        counts = walk_state_matrix(NF_STATE, demos.phases, demos.smoothed)
        if method == "nf":
            policy = fit_normal_fit(counts, demos.corrections, min_points=nf_min_points)
        else:
            policy = fit_lwr(demos.phases, counts, demos.corrections, cycle_length=t_len, bandwidth=lwr_bandwidth)
    fit_s = time.perf_counter() - t0
    provenance = {
        "tool": "mrmc fit",
        "method": method,
        "parameters": {"cycle_length": t_len, "cycle": cycle_path, "select": use_selection,
                       **({"bandwidth": lwr_bandwidth} if method == "lwr" else {}),
                       **({"min_points": nf_min_points} if method == "nf" else {}),
                       "k_sigma": k_sigma, "window_ticks": window_ticks,
                       "include": [[i, list(r)] for i, r in include], "exclude": [[i, list(r)] for i, r in exclude]},
        "sessions": [{"source": lg.source, "ticks": len(lg), "duration_s": lg.duration_s, "space": lg.space,
                      "selection": sel.report} for lg, sel in zip(logs, selections)],
        "n_demonstrations": len(demos),
        "fit_s": fit_s,
    }
    return FitResult(policy, provenance, demos, selections)


def append_to_database(directory: str | Path, logs: Sequence[WalkSessionLog], demos: Demonstrations) -> dict[str, Any]:
    """Append the demonstrations to ``DIR/walk_<space>.demos``; sessions already there are skipped."""
    from robot_side.mc.demonstrations import CORRECT, DemonstrationDatabase

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    space = logs[0].space
    path = directory / f"walk_{space}.demos"
    meta = {"domain": "walk", "space": space, "state_names": list(DATABASE_STATE_NAMES),
            "action_names": list(logs[0].signal_names)}
    added, skipped = 0, []
    with DemonstrationDatabase(path, meta=meta) as db:
        if db.meta.get("state_names") != meta["state_names"] or db.meta.get("action_names") != meta["action_names"]:
            raise FitError(f"{path}: holds {db.meta.get('state_names')} -> {db.meta.get('action_names')}, "
                           f"not {meta['state_names']} -> {meta['action_names']}")
        known = set(db.sessions())
        for i, lg in enumerate(logs):
            if lg.source in known:
                skipped.append(lg.source)
                continue
            m = demos.session == i
            if not m.any():
                continue
            states = np.column_stack([demos.phases[m].astype(float), demos.smoothed[m]])
            db.append_many(states, demos.corrections[m], resolution=0, kind=CORRECT, session=lg.source,
                           t_ns=np.rint(demos.time_s[m] * 1e9).astype(np.int64), tick=demos.tick[m])
            added += int(m.sum())
        total = len(db)
    if skipped:
        log.info("%s: already holds %s; not appended again", path, ", ".join(skipped))
    return {"path": str(path), "appended": added, "skipped_sessions": skipped, "total": total}


def compensate_delays(logs: Sequence[WalkSessionLog], cycle: WalkCycle | None,
                      max_delay_s: float) -> tuple[list[WalkSessionLog], list[dict[str, Any]]]:
    """Each session with its corrections paired with the state they answered (``tools.logs.teacher_delay``)."""
    from tools.logs.teacher_delay import delay_compensated, estimate_reaction_delay

    out, report = [], []
    for lg in logs:
        est = estimate_reaction_delay(lg, cycle=cycle, max_lag_s=max_delay_s)
        out.append(delay_compensated(lg, est.lag_ticks))
        report.append({"source": lg.source, "lag_ticks": est.lag_ticks, "lag_s": est.lag_s,
                       "explained_at_lag": float(est.explained_by_lag[est.lag_ticks]),
                       "explained_at_zero": float(est.explained_by_lag[0])})
    return out, report


