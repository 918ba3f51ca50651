"""``mrmc review SESSION.rrd [--out DIR] [--cycle FILE] [--viewer] [--json]``: summary and plots."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from robot_side.recording.viewer import has_display
from robot_side.walk.cycle import CycleFileError, cycle_path_argument, load_cycle
from tools.cli import reason
from tools.logs.reader import NotAnRrdError
from tools.review.summary import format_summary, open_viewer, review_session
from tools.logs.selection import (
    DEFAULT_K_SIGMA,
    DEFAULT_WINDOW_TICKS,
    SelectionError,
    parse_range,
)
from tools.logs.walk_log import WalkLogError

log = logging.getLogger("mrmc.review")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("session", type=Path, help="the session .rrd (from mrmc robot --record / mrmc demo)")
    parser.add_argument("--out", type=Path, default=None, help="folder for the PNGs (default: <session>_review)")
    parser.add_argument("--cycle", type=cycle_path_argument, default=None, metavar="FILE|default",
                        help="walk cycle .npz whose sensor model to use (default: the model the daemon logged)")
    parser.add_argument("--k-sigma", type=float, default=DEFAULT_K_SIGMA, help="selection band K (mu +- K sigma)")
    parser.add_argument("--window-ticks", type=int, default=DEFAULT_WINDOW_TICKS,
                        help="selection: ticks within which the sensors must return into the band")
    parser.add_argument("--include", action="append", default=[], metavar="T0:T1",
                        help="seconds from the session start whose corrections are kept (repeatable)")
    parser.add_argument("--exclude", action="append", default=[], metavar="T0:T1",
                        help="seconds from the session start that are dropped (repeatable)")
    parser.add_argument("--viewer", action="store_true", help="also open the Rerun viewer with the daemon's layout")
    parser.add_argument("--json", action="store_true", help="print one JSON object (summary + plot files)")


def main(args: argparse.Namespace) -> int:
    try:
        cycle = load_cycle(args.cycle) if args.cycle is not None else None
        include = tuple(parse_range(r) for r in args.include)
        exclude = tuple(parse_range(r) for r in args.exclude)
        review = review_session(args.session, args.out, cycle=cycle, k_sigma=args.k_sigma,
                                window_ticks=args.window_ticks, include=include, exclude=exclude)
    except (FileNotFoundError, NotAnRrdError, WalkLogError, CycleFileError, SelectionError) as exc:
        log.error("%s", reason(exc))
        return 2
    viewer = None
    if args.viewer and not has_display():
        log.warning("--viewer: no display here (DISPLAY and WAYLAND_DISPLAY unset); open it where there is one: "
                    "rerun %s", args.session)
    elif args.viewer:
        out_dir = review.plots[0].parent if review.plots else args.session.parent
        viewer = open_viewer(args.session, out_dir)
        log.info("viewer: %s", " ".join(viewer))
    if args.json:
        result = {"summary": review.summary, "plots": [str(p) for p in review.plots]}
        if viewer is not None:
            result["viewer_command"] = viewer
        json.dump(result, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(format_summary(review.summary))
        for p in review.plots:
            print(f"plot               {p}")
    return 0
