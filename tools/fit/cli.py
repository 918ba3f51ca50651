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
from pathlib import Path

from robot_side.walk.cycle import CycleFileError, cycle_path_argument, load_cycle
from tools.cli import reason
from tools.fit.correction_policy import (
    METHODS,
    FitError,
    append_to_database,
    compensate_delays,
    fit_policy,
    parse_session_range,
)
from tools.logs.reader import NotAnRrdError
from tools.logs.selection import DEFAULT_K_SIGMA, DEFAULT_WINDOW_TICKS, SelectionError
from tools.logs.teacher_delay import DelayEstimateError
from tools.logs.walk_log import WalkLogError, read_walk_log

log = logging.getLogger("mrmc.fit")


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
