"""``mrmc walk capture``: capture an open-loop walk cycle from the engine (thesis 4.2.1)."""

from __future__ import annotations

import argparse
import json
import logging
import shlex
import sys

from sim_bridge.walk_capture import CaptureConfig, capture_cycle
from sim_bridge.walk_uncertainty import resolve_uncertainty

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    # The defaults are those of the shipped default cycle (robot_side/walk/default_cycle.npz).
    parser.add_argument("--walks", type=int, default=6, help="walks that did not fall to record")
    parser.add_argument("--seed", type=int, default=1000, help="walk i uses seed + i (fallen walks are replaced)")
    parser.add_argument("--seconds", type=float, default=16.0, help="simulated seconds per walk")
    parser.add_argument("--skip-cycles", type=int, default=3, help="start-up cycles left out")
    parser.add_argument("--uncertainty", default="default",
                        help="the simulated world the engine walks in: a level name (default default) or a JSON "
                             'table such as \'{"level": "stance_sag", "robot_seed": 1}\' (a cycle of that robot)')
    parser.add_argument("-o", "--output", default="walk_cycle.npz", help="cycle file to write")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    try:
        uncertainty = (json.loads(args.uncertainty) if args.uncertainty.lstrip().startswith("{")
                       else args.uncertainty)
        resolve_uncertainty(uncertainty)  # an unknown level or key is an error before any walk
        config = CaptureConfig(walks=args.walks, seed=args.seed, seconds=args.seconds,
                               skip_cycles=args.skip_cycles, uncertainty=uncertainty)
    except (ValueError, TypeError) as exc:
        print(f"mrmc walk capture: {exc}", file=sys.stderr)
        return 2
    command_line = (f"mrmc walk capture --walks {args.walks} --seed {args.seed} --seconds {args.seconds:g} "
                    f"--skip-cycles {args.skip_cycles} --uncertainty {shlex.quote(args.uncertainty)} -o {args.output}")
    try:
        cycle = capture_cycle(config, command_line=command_line)
    except RuntimeError as exc:
        print(f"mrmc walk capture: {exc}", file=sys.stderr)
        return 1
    path = cycle.save(args.output)
    prov = cycle.provenance
    log.info("wrote %s: T=%d from %d cycles of %d walks", path, cycle.length, prov["cycles_used"], prov["walks_used"])
    if args.json:
        print(json.dumps({"path": str(path), "cycle_ticks": cycle.length, "cycles_used": prov["cycles_used"],
                          "walks_used": prov["walks_used"], "seeds_fell": prov["seeds_fell"]}))
    else:
        print(f"{path}: T={cycle.length} ticks, {prov['cycles_used']} cycles from {prov['walks_used']} walks")
    return 0
