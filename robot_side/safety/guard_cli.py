"""``mrmc guard``: rest a Nao when the daemon's heartbeat (its state broadcast) stops.

    mrmc guard --endpoint naoqi://HOST[:PORT] --connect tcp/DAEMON:7447 [--prefix mrmc] [--robot nao]
               [--heartbeat-timeout-ms 200] [--on-timeout rest|release] [--no-lowlatency] [--json]

``mrmc robot`` starts one itself for NAOqi endpoints (``[guard] enabled``); run it by hand to
guard a daemon elsewhere (on the robot, it also catches a lost link). It prints a ready
line on stdout once its sessions are open, and exits after it has rested the robot (0), on
SIGINT/SIGTERM without acting (0), or when it cannot act (1). See ``robot_side.safety.guard``.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

from robot_side.safety.guard import ON_TIMEOUT, READY_LINE, run_guard
from robot_side.link.stop_signals import stop_on_signals
from robot_side.link.transport import DEFAULT_PREFIX, DEFAULT_ROBOT, Keys

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--endpoint", required=True, help="the robot: naoqi://HOST[:PORT]")
    parser.add_argument("--connect", action="append", required=True, metavar="ENDPOINT",
                        help="the daemon's Zenoh endpoint (repeatable)")
    parser.add_argument("--prefix", default=DEFAULT_PREFIX, help="key-expression prefix ([zenoh] prefix)")
    parser.add_argument("--robot", default=DEFAULT_ROBOT, help="robot name in key expressions ([zenoh] robot)")
    parser.add_argument("--heartbeat-timeout-ms", type=float, default=200.0,
                        help="silence that counts as a dead daemon (default 200 ms)")
    parser.add_argument("--on-timeout", choices=ON_TIMEOUT, default="rest",
                        help="ALMotion.rest() or stiffness off (the endpoint's on_exit)")
    parser.add_argument("--no-lowlatency", action="store_true", help="for a daemon with [zenoh] lowlatency = false")
    parser.add_argument("--zenoh-config", metavar="FILE", default=None,
                        help="the daemon's Zenoh JSON5 file (TLS, access control), connecting to --connect")
    parser.add_argument("--json", action="store_true", help="print what it did as one JSON object on exit")


def main(args: argparse.Namespace) -> int:
    if not 10.0 <= args.heartbeat_timeout_ms <= 10000.0:
        print(f"mrmc guard: --heartbeat-timeout-ms {args.heartbeat_timeout_ms}: allowed range is 10 .. 10000",
              file=sys.stderr)
        return 2
    if not args.endpoint.startswith("naoqi"):
        print(f"mrmc guard: --endpoint {args.endpoint!r}: only naoqi://HOST[:PORT] robots can be guarded",
              file=sys.stderr)
        return 2

    def ready() -> None:
        print(READY_LINE, flush=True)

    with stop_on_signals("guard") as stop:
        result = run_guard(naoqi_url=args.endpoint, connect=list(args.connect), keys=Keys(args.prefix, args.robot),
                           heartbeat_timeout_ms=args.heartbeat_timeout_ms, on_timeout=args.on_timeout,
                           lowlatency=not args.no_lowlatency, stop_event=stop, ready=ready,
                           zenoh_config_file=args.zenoh_config)
    if result.error:
        log.error("guard: %s", result.error)
    if args.json:
        print(json.dumps(result.to_json()), flush=True)
    return 1 if result.error else 0
