"""The teacher-side link options every teacher command shares (``mrmc teleop``, ``mrmc stop``,
``mrmc estop``): robot and prefix, endpoints, session mode, transport, a Zenoh config file."""

from __future__ import annotations

import argparse

import zenoh

from robot_side.link.transport import (
    ZENOH_MODES,
    Keys,
    add_session_arguments,
    command_line_config,
    config_file_from,
    session_endpoints,
    session_keys,
)


def add_link_arguments(parser: argparse.ArgumentParser) -> None:
    """The shared session options (robot_side.link.transport.add_session_arguments) and the
    teacher's own two: the transport and the session mode."""
    add_session_arguments(parser, listens=False, overrides="--mode and --no-lowlatency")
    parser.add_argument("--no-lowlatency", dest="lowlatency", action="store_false",
                        help="Zenoh's default transport instead of the low-latency one (must match the robot's "
                             "[zenoh] lowlatency)")
    add_mode_argument(parser)


def add_mode_argument(parser: argparse.ArgumentParser) -> None:
    """``--mode peer|client``: straight to the robot, or through a Zenoh router (a team's)."""
    parser.add_argument("--mode", choices=ZENOH_MODES, default="peer",
                        help="Zenoh session mode: peer (connect to the robot, the default) or client "
                             "(through a Zenoh router given with --connect)")


def link_keys(args: argparse.Namespace) -> Keys:
    return session_keys(args)


def default_connect(args: argparse.Namespace) -> list[str]:
    """Where the teacher connects when --connect is not given: the daemon on loopback (none with --listen)."""
    return session_endpoints(args, listens=False)[1]


def link_config(args: argparse.Namespace) -> zenoh.Config:
    """The session configuration these options describe (ZenohConfigError for a bad file)."""
    conf = command_line_config(args.zenoh_config, listen=args.listen, connect=args.connect,
                               default_connect=default_connect(args), lowlatency=args.lowlatency, mode=args.mode)
    if config_file_from(args.zenoh_config) is None:
        # The teacher may start before the robot daemon: retry the connect often (zenoh's default
        # starts at 1 s), so the stream reaches the robot within ~0.2 s of it listening.
        conf.insert_json5("connect/retry", "{period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2}")
    return conf
