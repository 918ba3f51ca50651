"""``mrmc robot``: the robot-side 50 Hz daemon.

    mrmc robot --endpoint standin|sim [--config FILE] [--seconds T] [--record OUT.rrd]
               [--spawn] [--rerun-url URL] [--serve-web] [--listen ENDPOINT] [--json]

SIGINT / SIGTERM stop it after the current tick; the endpoint, the Zenoh session and the
recording are released before it exits. With ``--json`` the session summary is the one
JSON object on stdout. Exit codes (``robot_side.failure``): 0 a full run, 2 bad config,
3 robot lost, 4 sensor fault, 5 error in a tick, 6 overruns in a row, 7 loop stalled past
the guard's timeout; every failure ends in the safe posture before release.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys

from robot_side.config import ConfigError, EndpointConfig, ZenohConfig, load_config
from robot_side.endpoint import EndpointError
from robot_side.endpoints import ENDPOINTS, scheme_of
from robot_side.failure import EXIT_CODES
from robot_side.stop_signals import stop_on_signals
from robot_side.viewer import add_viewer_arguments, viewer_options

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--endpoint", help=f"endpoint URL, overrides [endpoint] url ({', '.join(ENDPOINTS)})")
    parser.add_argument("--config", help="a daemon TOML config over the defaults (robot_side/configs/default.toml)")
    parser.add_argument("--seconds", type=float, help="stop after this many seconds of ticks (default: run until SIGINT)")
    parser.add_argument("--record", metavar="OUT.rrd", help="write the session's Rerun recording here")
    add_viewer_arguments(parser, deprecated_connect=True)
    parser.add_argument("--listen", action="append", metavar="ENDPOINT",
                        help="Zenoh endpoint to listen on, overrides [zenoh] listen (repeatable)")
    parser.add_argument("--policy", metavar="POLICY.npz",
                        help="run autonomously: the model plus this correction policy (mrmc fit); a teacher overrides it")
    parser.add_argument("--json", action="store_true", help="print the session summary as one JSON object")


def main(args: argparse.Namespace) -> int:
    from robot_side.daemon import RobotDaemon

    try:
        config = load_config(args.config)
        if args.endpoint:
            endpoint = dataclasses.replace(config.endpoint, url=args.endpoint)
            # Options in the config belong to the configured endpoint class; a different one starts clean.
            if scheme_of(endpoint.url) != scheme_of(config.endpoint.url):
                endpoint = EndpointConfig(url=args.endpoint)
            if scheme_of(endpoint.url) not in ENDPOINTS:
                raise ConfigError(f"--endpoint {args.endpoint!r}: allowed values are {', '.join(ENDPOINTS)}")
            config = dataclasses.replace(config, endpoint=endpoint)
        if args.listen:
            config = dataclasses.replace(
                config, zenoh=ZenohConfig(config.zenoh.prefix, config.zenoh.robot, tuple(args.listen), config.zenoh.connect)
            )
        if args.seconds is not None and not args.seconds > 0:
            raise ConfigError(f"--seconds {args.seconds}: must be > 0")
        # Build (not yet enter) the daemon here so a bad config or policy file exits 2 before anything starts.
        daemon = RobotDaemon(config, record_path=args.record, viewer=viewer_options(args), policy_path=args.policy)
    except (ConfigError, ValueError) as exc:  # PolicyFileError and CycleFileError are ValueErrors
        print(f"mrmc robot: {exc}", file=sys.stderr)
        return 2

    try:
        with stop_on_signals("robot daemon") as stop:
            log.info("robot daemon: endpoint %s, listening on %s", config.endpoint.url, ", ".join(config.zenoh.listen))
            with daemon:
                summary = daemon.run(seconds=args.seconds, stop_event=stop)
    except EndpointError as exc:
        # Raised on enter: the robot is not there or not usable; what was opened is released.
        print(f"mrmc robot: {exc}", file=sys.stderr)
        return EXIT_CODES["endpoint_lost"]
    result = summary.to_json()
    log.info(
        "ticks %d, overruns %d, corrected ticks %d, rejected %d, distance %s m%s",
        summary.ticks, summary.overruns, summary.corrected_ticks, summary.rejected,
        "n/a" if summary.distance_m is None else f"{summary.distance_m:.3f}",
        f", recording {summary.rrd} (open with: rerun {summary.rrd})" if summary.rrd else "",
    )
    if summary.failure is not None:
        log.error("stopped by %s at tick %d: %s (exit code %d)", summary.failure.kind, summary.failure.tick,
                  summary.failure.detail, summary.exit_code)
    if args.json:
        print(json.dumps(result))
    # Scripts tell a full run from each kind of failure (the summary says which and why).
    return summary.exit_code
