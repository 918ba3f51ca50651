"""``mrmc bench loop``: the daemon's real tick under a real 1 kHz teacher stream.

Everything a live session does per tick — PyBullet step, control, intake drain, Rerun
logging to a file, state broadcast — with a scripted ``mrmc teleop`` process streaming at
1 kHz over Zenoh on loopback. Reports the period error (actual tick start spacing minus
20 ms), overruns, tick work and logging time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import tempfile
from pathlib import Path

import numpy as np

from robot_side.config import load_config
from robot_side.common.stats import percentiles
from tools.ops.scripted_session import (
    add_zenoh_config_arguments,
    run_scripted_session,
    zenoh_configs_from,
)

log = logging.getLogger("mrmc.bench.loop")


# The --compare-* arms: [log] settings each pair of runs alternates between.
COMPARISONS: dict[str, dict[str, dict[str, bool]]] = {
    "body": {"with_body": {"body": True}, "without_body": {"body": False}},
    "send": {"send_thread": {"send_thread": True}, "send_in_tick": {"send_thread": False}},
}


def run(*, seconds: float = 30.0, endpoint_url: str = "sim", zenoh_configs: tuple[str, str] | None = None,
        body: bool = True, send_thread: bool = True) -> dict:
    log_config = dataclasses.replace(load_config().log, body=body, send_thread=send_thread)
    with tempfile.TemporaryDirectory() as tmp:
        session = run_scripted_session(seconds=seconds, endpoint_url=endpoint_url,
                                       record_path=Path(tmp) / "bench.rrd", zenoh_configs=zenoh_configs,
                                       log_config=log_config)
    s = session.summary
    t = s.timings
    budget_ms = 1e3 / 50.0
    period_error = np.abs(t.period_error_ms)
    logging_ms = percentiles(t.logging_ms)
    return {
        "ticks": s.ticks,
        "overruns": s.overruns,
        "late": s.late,
        "overruns_beyond_2_periods": int(np.sum(period_error[np.isfinite(period_error)] > 2 * budget_ms)),
        "period_error_ms": percentiles(period_error),
        "tick_work_ms": percentiles(t.tick_work_ms),
        "logging_ms": logging_ms,
        "logging_share_of_budget_p99": (logging_ms["p99"] or 0.0) / budget_ms,
        # The chunks' building and sending, on the sender's thread (robot_side.recording.columns): CPU the
        # tick does not wait for, reported beside it so that none of logging's cost is hidden.
        "sender_send_ms": percentiles(np.asarray(s.recording_sender.get("send_ms", []), dtype=float)),
        "sender_max_backlog": s.recording_sender.get("max_backlog"),
        "sender_failures": s.recording_sender.get("failures"),
        "teacher_sent": session.teacher.get("sent"),
        "samples_accepted": s.intake.get("accepted"),
        "endpoint": endpoint_url,
        "body": body,
        "send_thread": send_thread,
    }


def compare(kind: str, *, seconds: float, endpoint_url: str = "sim", repeats: int = 3) -> dict:
    """Alternate runs of the two arms of ``COMPARISONS[kind]``; medians over the runs of each arm."""
    arms = COMPARISONS[kind]
    runs: dict[str, list[dict]] = {name: [] for name in arms}
    for _ in range(repeats):
        for name, settings in arms.items():
            runs[name].append(run(seconds=seconds, endpoint_url=endpoint_url, **settings))

    def med(name: str, key: str, q: str) -> float | None:
        values = [r[key][q] for r in runs[name] if r[key][q] is not None]
        return float(np.median(values)) if values else None

    out: dict = {name: {"logging_ms_p50_median": med(name, "logging_ms", "p50"),
                        "logging_ms_p99_median": med(name, "logging_ms", "p99"),
                        "period_error_ms_p99_median": med(name, "period_error_ms", "p99"),
                        "tick_work_ms_p99_median": med(name, "tick_work_ms", "p99"),
                        "sender_send_ms_p99_median": med(name, "sender_send_ms", "p99"),
                        "overruns": [r["overruns"] for r in rs],
                        "overruns_beyond_2_periods": [r["overruns_beyond_2_periods"] for r in rs]}
                 for name, rs in runs.items()}
    first, second = arms
    out.update(kind=kind, repeats=repeats, seconds=seconds,
               logging_share_of_budget_p99=out[first]["logging_ms_p99_median"] / (1e3 / 50.0),
               p99_ratio=out[first]["logging_ms_p99_median"] / max(1e-9, out[second]["logging_ms_p99_median"]))
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=30.0, help="length of the measured session (default 30)")
    parser.add_argument("--endpoint", default="sim", help="robot endpoint URL (default sim: the PyBullet Nao)")
    add_zenoh_config_arguments(parser)
    parser.add_argument("--compare-body", action="store_true",
                        help="alternate runs with and without the 3D body logging ([log] body) and compare")
    parser.add_argument("--compare-send", action="store_true",
                        help="alternate runs sending the recording's chunks from their own thread and from "
                             "the tick ([log] send_thread) and compare")
    parser.add_argument("--repeats", type=int, default=3, help="--compare-*: runs of each arm (default 3)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    kind = "body" if args.compare_body else "send" if args.compare_send else None
    if kind is not None:
        c = compare(kind, seconds=args.seconds, endpoint_url=args.endpoint, repeats=args.repeats)
        if args.json:
            print(json.dumps(c))
            return 0
        for name in COMPARISONS[kind]:
            r = c[name]
            print(f"{name:<13} (medians of {c['repeats']})  logging ms p50 {r['logging_ms_p50_median']:.3f}"
                  f"  p99 {r['logging_ms_p99_median']:.3f}  period error p99 {r['period_error_ms_p99_median']:.3f}"
                  f"  tick work p99 {r['tick_work_ms_p99_median']:.3f}  sender send p99 "
                  f"{r['sender_send_ms_p99_median'] or 0.0:.3f}  overruns {r['overruns']}")
        first, second = COMPARISONS[kind]
        print(f"{first}: logging p99 {c['logging_share_of_budget_p99']:.1%} of the 20 ms tick, "
              f"{c['p99_ratio']:.2f} x the p99 of {second}")
        return 0
    try:
        configs = zenoh_configs_from(args)
    except ValueError as exc:
        print(f"mrmc bench loop: {exc}", file=sys.stderr)
        return 2
    result = run(seconds=args.seconds, endpoint_url=args.endpoint, zenoh_configs=configs)
    if args.json:
        print(json.dumps(result))
        return 0
    pe, tw, lg = result["period_error_ms"], result["tick_work_ms"], result["logging_ms"]
    print(f"ticks {result['ticks']}  overruns {result['overruns']}  (beyond 2 periods: {result['overruns_beyond_2_periods']})")
    print(f"period error ms  p50 {pe['p50']:.3f}  p99 {pe['p99']:.3f}  max {pe['max']:.3f}")
    print(f"tick work ms     p50 {tw['p50']:.3f}  p99 {tw['p99']:.3f}")
    print(f"logging ms       p50 {lg['p50']:.3f}  p99 {lg['p99']:.3f}  ({result['logging_share_of_budget_p99']:.1%} of the 20 ms budget at p99)")
    sd = result["sender_send_ms"]
    if sd["p50"] is not None:
        print(f"sender thread    send ms p50 {sd['p50']:.3f}  p99 {sd['p99']:.3f}  (not in the tick; "
              f"largest backlog {result['sender_max_backlog']} chunks, {result['sender_failures']} failed)")
    return 0
