"""``mrmc walk advise``: apply A-OPI advice operators to a walk cycle file.

The operators given run in a fixed order (ScaleSwing, ChangeFeetDistance, ChangeArms); the
output cycle's provenance lists each one with its argument and time.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from robot_side.walk.advice import (
    ChangeArms,
    ChangeFeetDistance,
    ScaleSwing,
    apply_advice,
    feet_distance_m,
    hip_roll_amplitude_rad,
)
from robot_side.walk.cycle import (
    CycleFileError,
    cycle_path_argument,
    default_cycle_path,
    load_cycle,
)

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cycle", type=cycle_path_argument, default=None, metavar="FILE|default",
                        help="input walk cycle .npz (default: the shipped cycle, also named 'default')")
    parser.add_argument("--scale-swing", type=float, default=None, metavar="K",
                        help="ScaleSwing(K): scale the hip roll swing by K (thesis: [0, 1]; up to 2 accepted)")
    parser.add_argument("--change-feet-distance", type=float, default=None, metavar="D_MM",
                        help="ChangeFeetDistance(D): D mm more between the feet (negative: closer)")
    parser.add_argument("--change-arms", type=float, default=None, metavar="RAD",
                        help="ChangeArms(RAD): raise (>0) or lower (<0) the arms in the Y-Z plane")
    parser.add_argument("-o", "--output", type=Path, required=True, help="output walk cycle .npz")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    src = args.cycle if args.cycle is not None else default_cycle_path()
    ops = []
    try:
        if args.scale_swing is not None:
            ops.append(ScaleSwing(args.scale_swing))
        if args.change_feet_distance is not None:
            ops.append(ChangeFeetDistance(args.change_feet_distance))
        if args.change_arms is not None:
            ops.append(ChangeArms(args.change_arms))
    except ValueError as exc:
        log.error("%s", exc)
        return 2
    if not ops:
        log.error("give at least one of --scale-swing, --change-feet-distance, --change-arms")
        return 2
    try:
        cycle = load_cycle(src)
    except CycleFileError as exc:
        log.error("%s", exc)
        return 2  # bad input, as every other command
    out = apply_advice(cycle, ops)
    out.save(args.output)
    new_records = out.provenance["advice"][-len(ops):]
    result = {
        "input": str(src), "output": str(args.output), "advice": new_records,
        "hip_roll_amplitude_rad": {"before": hip_roll_amplitude_rad(cycle), "after": hip_roll_amplitude_rad(out)},
        "feet_distance_m": {"before": feet_distance_m(cycle), "after": feet_distance_m(out)},
    }
    for rec in new_records:
        log.info("applied %s(%s)", rec["operator"], ", ".join(f"{k}={v}" for k, v in rec["args"].items()))
    log.info("wrote %s", args.output)
    if args.json:
        sys.stdout.write(json.dumps(result) + "\n")
    return 0
