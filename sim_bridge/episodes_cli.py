"""``mrmc walk run``: walk episodes of a controller and the distance walked before falling."""

from __future__ import annotations

import argparse
import json
import sys

from robot_side.walk.cycle import cycle_path_argument, default_cycle_path, load_cycle
from sim_bridge.episodes import (
    UNCERTAINTY_LEVELS,
    make_controller,
    run_episodes,
    summarize,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--controller", choices=("engine", "openloop"), required=True,
                        help="engine: the black-box ZMP walk; openloop: playback of a walk cycle")
    parser.add_argument("--cycle", type=cycle_path_argument, default=None, metavar="FILE|default",
                        help="walk cycle file for openloop (default: the shipped one)")
    parser.add_argument("--uncertainty", choices=UNCERTAINTY_LEVELS, default="default",
                        help="uncertainty level of the simulated world (default: default, the servo world; pushes: the previous push world)")
    parser.add_argument("--runs", type=int, default=10, help="episodes to run (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="run i uses seed + i (default 0)")
    parser.add_argument("--max-seconds", type=float, default=60.0, help="time cap of each run (simulated)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    if args.runs < 1 or args.max_seconds <= 0:
        print("mrmc walk run: --runs must be >= 1 and --max-seconds > 0", file=sys.stderr)
        return 2
    cycle = None
    if args.controller == "openloop":
        cycle = load_cycle(args.cycle or default_cycle_path())
    results = run_episodes(
        lambda: make_controller(args.controller, cycle=cycle),
        runs=args.runs, seed=args.seed, uncertainty=args.uncertainty, max_seconds=args.max_seconds,
    )
    summary = summarize(results)
    if args.json:
        print(json.dumps(summary))
        return 0
    print(f"{'seed':>6} {'distance_m':>11} {'fell':>5} {'time_s':>7}")
    for r in results:
        print(f"{r.seed:>6} {r.distance_m:>11.3f} {r.fell!s:>5} {r.time_s:>7.2f}")
    print(f"mean {summary['mean_distance_m']:.3f} m, max {summary['max_distance_m']:.3f} m, "
          f"fell {summary['fall_fraction'] * 100:.0f}% of {len(results)} runs")
    return 0
