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
from robot_side.stats import percentiles
from tools.scripted_session import (
    add_zenoh_config_arguments,
    run_scripted_session,
    zenoh_configs_from,
)

log = logging.getLogger("mrmc.bench.loop")


def run(*, seconds: float = 30.0, endpoint_url: str = "sim", zenoh_configs: tuple[str, str] | None = None,
        body: bool = True) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        session = run_scripted_session(seconds=seconds, endpoint_url=endpoint_url,
                                       record_path=Path(tmp) / "bench.rrd", zenoh_configs=zenoh_configs,
                                       log_config=dataclasses.replace(load_config().log, body=body))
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
        "teacher_sent": session.teacher.get("sent"),
        "samples_accepted": s.intake.get("accepted"),
        "endpoint": endpoint_url,
        "body": body,
    }


def compare_body(*, seconds: float, endpoint_url: str = "sim", repeats: int = 3) -> dict:
    """Alternate runs with and without the 3D body logging; medians of the logging p50/p99."""
    runs: dict[str, list[dict]] = {"with_body": [], "without_body": []}
    for _ in range(repeats):
        runs["with_body"].append(run(seconds=seconds, endpoint_url=endpoint_url, body=True))
        runs["without_body"].append(run(seconds=seconds, endpoint_url=endpoint_url, body=False))

    def med(name: str, q: str) -> float:
        return float(np.median([r["logging_ms"][q] for r in runs[name]]))

    out = {name: {"logging_ms_p50_median": med(name, "p50"), "logging_ms_p99_median": med(name, "p99"),
                  "overruns": [r["overruns"] for r in rs]} for name, rs in runs.items()}
    out["repeats"] = repeats
    out["seconds"] = seconds
    out["logging_share_of_budget_p99_with_body"] = out["with_body"]["logging_ms_p99_median"] / (1e3 / 50.0)
    out["p99_ratio_with_to_without_body"] = (out["with_body"]["logging_ms_p99_median"]
                                             / max(1e-9, out["without_body"]["logging_ms_p99_median"]))
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=30.0, help="length of the measured session (default 30)")
    parser.add_argument("--endpoint", default="sim", help="robot endpoint URL (default sim: the PyBullet Nao)")
    add_zenoh_config_arguments(parser)
    parser.add_argument("--compare-body", action="store_true",
                        help="alternate runs with and without the 3D body logging ([log] body) and compare")
    parser.add_argument("--repeats", type=int, default=3, help="--compare-body: runs of each kind (default 3)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    if args.compare_body:
        c = compare_body(seconds=args.seconds, endpoint_url=args.endpoint, repeats=args.repeats)
        if args.json:
            print(json.dumps(c))
            return 0
        for name in ("with_body", "without_body"):
            print(f"{name:<13} logging ms (median of {c['repeats']})  p50 {c[name]['logging_ms_p50_median']:.3f}"
                  f"  p99 {c[name]['logging_ms_p99_median']:.3f}  overruns {c[name]['overruns']}")
        print(f"with the body: p99 {c['logging_share_of_budget_p99_with_body']:.1%} of the 20 ms tick, "
              f"{c['p99_ratio_with_to_without_body']:.2f} x the p99 without it")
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
    return 0
