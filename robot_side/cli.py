"""``mrmc robot``: the robot-side 50 Hz daemon.

    mrmc robot --endpoint standin|sim|naoqi://HOST|lola[:///PATH] [--config FILE] [--seconds T]
               [--record OUT.rrd] [--spawn] [--rerun-url URL] [--serve-web [--bind HOST]]
               [--listen ENDPOINT] [--robot NAME] [--json]
    mrmc robot check --endpoint ... [--yes] [--dry-run]     (robot_side.endpoints.bringup_check)

SIGINT / SIGTERM stop it after the current tick; the endpoint, the Zenoh session and the
recording are released before it exits. With ``--json`` the session summary is the one
JSON object on stdout. Exit codes (``robot_side.safety.failure``): 0 a full run, 2 bad config,
3 robot lost, 4 sensor fault, 5 error in a tick, 6 overruns in a row, 7 loop stalled past
the guard's timeout (or past the staleness timeout while something else rested the robot),
8 fallen (or not upright at the start); every failure ends in the safe posture before
release, except where the robot was rested by another or never driven (7, 8 at the start).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys

from robot_side.config import ConfigError, load_config
from robot_side.endpoints.protocol import EndpointError
from robot_side.endpoints.table import url_forms
from robot_side.safety.failure import EXIT_CODES, EXIT_CONFIG
from robot_side.endpoints.naoqi.auth import EndpointRefused
from robot_side.link.stop_signals import stop_on_signals
from robot_side.link.transport import (
    ZenohConfigError,
    add_zenoh_config_argument,
    robot_name_argument,
    zenoh_endpoint_argument,
)
from robot_side.recording.viewer import ViewerOptionError, add_viewer_arguments, viewer_options

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from robot_side.endpoints import bringup_check
    sub = parser.add_subparsers(dest="robot_command", metavar="{check}",
                                help="check: a guided first hour on a real Nao (mrmc robot check --help)")
    check = sub.add_parser("check", help="a guided first hour on a real Nao, step by step",
                           description="a guided first hour on a real Nao: each step printed and confirmed, "
                                       "stopping at the first surprise")
    bringup_check.add_arguments(check)
    parser.add_argument("--endpoint", help=f"endpoint URL, overrides [endpoint] url ({url_forms()})")
    parser.add_argument("--config", help="a daemon TOML config over the defaults "
                        "(documented in robot_side/configs/default.toml)")
    parser.add_argument("--seconds", type=float, help="stop after this many seconds of ticks (default: run until SIGINT)")
    parser.add_argument("--record", metavar="OUT.rrd", help="write the session's Rerun recording here")
    add_viewer_arguments(parser, deprecated_connect=True)
    parser.add_argument("--listen", action="append", metavar="ENDPOINT", type=zenoh_endpoint_argument,
                        help="Zenoh endpoint to listen on, overrides [zenoh] listen and a Zenoh config file's "
                             "listen/endpoints (repeatable)")
    add_zenoh_config_argument(parser, overrides="[zenoh] config_file")
    parser.add_argument("--robot", metavar="NAME", default=None, type=robot_name_argument,
                        help="the robot's name in the key expressions, overrides [zenoh] robot (several robots "
                             "through one router each need their own)")
    parser.add_argument("--policy", metavar="POLICY.npz",
                        help="run autonomously: the model plus this correction policy (mrmc fit); a teacher overrides it")
    parser.add_argument("--json", action="store_true", help="print the session summary as one JSON object")


def main(args: argparse.Namespace) -> int:
    if getattr(args, "robot_command", None) == "check":
        from robot_side.endpoints.bringup_check import main as check_main

        return check_main(args)
    from robot_side.daemon import RobotDaemon

    try:
        config = load_config(args.config, endpoint_url=args.endpoint or None)
        if args.zenoh_config:
            config = dataclasses.replace(config, zenoh=dataclasses.replace(config.zenoh, config_file=args.zenoh_config))
        if args.robot is not None:
            config = dataclasses.replace(config, zenoh=dataclasses.replace(config.zenoh, robot=args.robot))
        if args.seconds is not None and not args.seconds > 0:
            raise ConfigError(f"--seconds {args.seconds}: must be > 0")
        # Build (not yet enter) the daemon here so a bad config or policy file exits 2 before anything starts.
        daemon = RobotDaemon(config, record_path=args.record, viewer=viewer_options(args), policy_path=args.policy,
                             listen=args.listen)
    except (ConfigError, ValueError) as exc:  # PolicyFileError and CycleFileError are ValueErrors
        print(f"mrmc robot: {exc}", file=sys.stderr)
        return 2

    try:
        with stop_on_signals("robot daemon") as stop:
            with daemon:
                # Only once the session is open: a port already taken is reported instead, in one line.
                log.info("robot daemon: endpoint %s, zenoh %s", config.endpoint.url,
                         f"config {config.zenoh.config_file}" if config.zenoh.config_file
                         else f"{config.zenoh.mode}, listening on {', '.join(args.listen or config.zenoh.listen)}")
                summary = daemon.run(seconds=args.seconds, stop_event=stop)
    except EndpointRefused as exc:
        # The robot is there but refuses this configuration (credentials, TLS, its NAOqi version).
        print(f"mrmc robot: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    except EndpointError as exc:
        # Raised on enter: the robot is not there or not usable; what was opened is released.
        print(f"mrmc robot: {exc}", file=sys.stderr)
        return EXIT_CODES["endpoint_lost"]
    except (ZenohConfigError, ViewerOptionError) as exc:
        # A Zenoh configuration that does not load, a session that does not open, a viewer port taken.
        print(f"mrmc robot: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    result = summary.to_json()
    log.info(
        "ticks %d, overruns %d, corrected ticks %d, rejected samples %s, distance %s%s",
        summary.ticks, summary.overruns, summary.corrected_ticks, summary.rejected_text, summary.distance_text,
        f", recording {summary.rrd} (open with: rerun {summary.rrd})" if summary.rrd else "",
    )
    if daemon.controller.policy is not None:
        # "corrected ticks" counts the teacher's; say what the policy did, or a policy run reads as idle.
        log.info("policy %s (%s): autonomous ticks %d of %d (the policy changed the command)",
                 args.policy, daemon.controller.policy.kind, summary.autonomous_ticks, summary.ticks)
        result["policy"] = str(args.policy)
    if summary.failure is not None:
        log.error("stopped by %s at tick %d: %s (exit code %d)", summary.failure.kind, summary.failure.tick,
                  summary.failure.detail, summary.exit_code)
    stop = summary.stop
    if stop.get("stopped"):
        by = "" if stop["stopped_by"] is None else f", sender {stop['stopped_by']:08x}"
        log.error("EMERGENCY STOP at tick %d (%s%s): the safe posture was held from then on",
                  stop["stop_tick"], stop["cause"], by)
    if args.json:
        print(json.dumps(result))
    # Scripts tell a full run from each kind of failure (the summary says which and why).
    return summary.exit_code
