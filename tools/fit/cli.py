"""``mrmc fit SESSION.rrd [...] --method {linear,nf,lwr} -o POLICY``: a correction policy from session logs.

Reads the sessions (every intact frame of a damaged one), selects the good demonstrations
(``tools.logs.selection``; ``--no-select`` keeps every non-zero correction), fits the walk policy
of ``robot_side.walk.policies`` and saves it with its provenance: the sessions, each one's
selection report, the method and its parameters, the number of demonstrations and the fit time.

A demonstration is one selected tick: the state is the walk phase and the smoothed sensors
(what the controller sees), the action the correction *as received* from the teacher (the
teleop profile's gamma is already in it; the robot-side gain and the every-m-th-tick
application are properties of the run, not of the teacher's demonstration).

The corrections must be in the method's space: ``nf`` fits joint-space sessions (rad), ``lwr``
task-space ones (m); ``linear`` is the hand-tuned coupling and uses no data.

``--database DIR`` also appends the demonstrations to the append-only database
``DIR/walk_<space>.demos`` (state = phase + the 7 smoothed sensors), skipping sessions already
in it, so a later fit can draw on everything ever taught.

Time ranges for ``--include`` / ``--exclude`` are ``T0:T1`` seconds from a session's start,
applied to every session, or ``I@T0:T1`` for the I-th session only (0-based).

``--delay-compensation`` estimates each session's teacher reaction delay by cross-correlating
the state's deviation from its normal with the corrections (``tools.logs.teacher_delay``), and pairs
each correction with the state that many ticks earlier before selecting and fitting.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.walk.cycle import (
    MODEL_SENSOR_NAMES,
    CycleFileError,
    WalkCycle,
    cycle_path_argument,
    load_cycle,
)
from tools.cli import reason
from tools.logs.reader import NotAnRrdError
from tools.logs.selection import (
    DEFAULT_K_SIGMA,
    DEFAULT_WINDOW_TICKS,
    SelectionError,
    parse_range,
    select,
)
from tools.logs.teacher_delay import DelayEstimateError
from tools.logs.walk_log import WalkLogError, WalkSessionLog, read_walk_log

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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sessions", nargs="+", type=Path, help="session .rrd files (same correction space)")
    parser.add_argument("--method", required=True, choices=METHODS,
                        help="linear: hand-tuned C = A X + B; nf: normal fit per accelerometer bin (joint "
                             "space); lwr: locally weighted regression per phase (task space)")
    parser.add_argument("-o", "--output", required=True, type=Path, help="the policy file to write (.npz)")
    parser.add_argument("--cycle", type=cycle_path_argument, default=None, metavar="FILE|default",
                        help="walk cycle .npz: its sensor model for selection and its length T "
                             "(default: the model the daemon logged, T from the logged phases)")
    parser.add_argument("--include", action="append", default=[], metavar="[I@]T0:T1",
                        help="keep the corrections in this time range (s from session start; repeatable)")
    parser.add_argument("--exclude", action="append", default=[], metavar="[I@]T0:T1",
                        help="drop this time range (s from session start; repeatable; wins over --include)")
    parser.add_argument("--no-select", action="store_true", help="keep every non-zero correction (no rule)")
    parser.add_argument("--k-sigma", type=float, default=DEFAULT_K_SIGMA, help="selection band K")
    parser.add_argument("--window-ticks", type=int, default=DEFAULT_WINDOW_TICKS,
                        help="selection: ticks within which the sensors must return into the band")
    parser.add_argument("--bandwidth", type=float, default=1.0,
                        help="lwr: the Gaussian kernel's bandwidth over the Mahalanobis distance")
    parser.add_argument("--min-points", type=int, default=3,
                        help="nf: the fewest corrections that make a bin populated")
    parser.add_argument("--delay-compensation", action="store_true",
                        help="estimate each session's teacher reaction delay (cross-correlation of state deviation "
                             "and correction) and pair each correction with the state it answered")
    parser.add_argument("--max-delay-s", type=float, default=1.0,
                        help="--delay-compensation: the longest delay considered (default 1.0 s)")
    parser.add_argument("--database", type=Path, default=None,
                        help="also append the demonstrations to DIR/walk_<space>.demos")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def main(args: argparse.Namespace) -> int:
    from robot_side.mc import save_policy

    t_start = time.perf_counter()
    try:
        cycle = load_cycle(args.cycle) if args.cycle is not None else None
        include = [parse_session_range(r) for r in args.include]
        exclude = [parse_session_range(r) for r in args.exclude]
        logs = [read_walk_log(p) for p in args.sessions]
        t_read = time.perf_counter() - t_start
        delays = None
        if args.delay_compensation:
            logs, delays = compensate_delays(logs, cycle, args.max_delay_s)
        result = fit_policy(logs, args.method, cycle=cycle, use_selection=not args.no_select,
                            k_sigma=args.k_sigma, window_ticks=args.window_ticks, include=include,
                            exclude=exclude, cycle_path=str(args.cycle) if args.cycle else None,
                            lwr_bandwidth=args.bandwidth, nf_min_points=args.min_points)
        database = append_to_database(args.database, logs, result.demonstrations) if args.database else None
    except (FileNotFoundError, NotAnRrdError, WalkLogError, CycleFileError, SelectionError, FitError,
            DelayEstimateError) as exc:
        log.error("%s", reason(exc))
        return 2
    provenance = dict(result.provenance)
    if delays is not None:
        provenance["delay_compensation"] = delays
    if database is not None:
        provenance["database"] = database
    args.output.parent.mkdir(parents=True, exist_ok=True)
    path = save_policy(result.policy, args.output, provenance)
    total_s = time.perf_counter() - t_start
    out = {"policy": str(path), "method": args.method, "kind": result.policy.kind,
           "n_demonstrations": provenance["n_demonstrations"],
           "sessions": [{"source": s["source"], "ticks": s["ticks"], **{k: s["selection"][k] for k in
                         ("intervening", "candidates", "rule_kept", "manually_included", "manually_excluded",
                          "final")}} for s in provenance["sessions"]],
           "read_s": t_read, "fit_s": provenance["fit_s"], "total_s": total_s, "database": database,
           "delay_compensation": delays}
    if args.json:
        json.dump(out, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(f"policy      {path} ({result.policy.kind}, {out['n_demonstrations']} demonstrations)")
        for d in delays or []:
            print(f"delay       {d['source']}: {d['lag_s'] * 1000:.0f} ms ({d['lag_ticks']} ticks)")
        for s in out["sessions"]:
            print(f"session     {s['source']}: {s['ticks']} ticks, {s['candidates']} corrections, kept {s['final']}")
        print(f"time        read {t_read:.2f} s, fit {out['fit_s']:.3f} s, total {total_s:.2f} s")
        if database is not None:
            print(f"database    {database['path']}: +{database['appended']} (total {database['total']})")
    return 0
