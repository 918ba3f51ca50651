"""``mrmc router``: a Zenoh router opened with zenoh's own library, for client-mode deployments.

    mrmc router [--listen tcp/127.0.0.1:7447] [--zenoh-config FILE] [--seconds T]

A lab that already runs a router (``zenohd``) needs none of this: point the daemon and the
teachers at it as clients (``[zenoh] mode = "client"``, ``connect = ["tcp/ROUTER:7447"]``;
``mrmc teleop --mode client --connect tcp/ROUTER:7447``). Like every mrmc session this
router uses the low-latency transport unless ``--no-lowlatency`` (mixed low-latency and
default links exchange every sample, see ``robot_side.link.transport.make_config``). Peer-mode
sessions behind a router receive nothing from each other (measured here): the mode must be
client. A team of robots through one router: ``mrmc keys init --router`` writes the router's
configuration (``router.json5``: TLS only, mutual TLS, the access control that keeps each
teacher to its own robot) for ``--zenoh-config``; ``mrmc bench fleet`` measures such a team.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time

from robot_side.link.stop_signals import stop_on_signals
from robot_side.link.transport import (
    DEFAULT_PORT,
    ZenohConfigError,
    add_zenoh_config_argument,
    config_file_from,
    load_config_file,
    loopback_endpoint,
    open_session,
)

log = logging.getLogger("mrmc.router")


def router_config(*, listen: list[str], lowlatency: bool = True, config_file: str | None = None):
    """A router's configuration: from ``config_file`` (its mode forced to router), else mrmc's defaults."""
    import zenoh

    file = config_file_from(config_file)
    conf = load_config_file(file) if file is not None else zenoh.Config()
    conf.insert_json5("mode", '"router"')
    if file is None or listen:
        conf.insert_json5("listen/endpoints", json.dumps(listen or [loopback_endpoint(DEFAULT_PORT)]))
    if file is None:
        conf.insert_json5("scouting/multicast/enabled", "false")
        if lowlatency:
            conf.insert_json5("transport/unicast/lowlatency", "true")
            conf.insert_json5("transport/unicast/qos/enabled", "false")
    return conf


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "A Zenoh router (zenoh's own library) that client-mode mrmc processes connect to."
    parser.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                        help=f"endpoint to listen on (repeatable; default {loopback_endpoint(DEFAULT_PORT)})")
    parser.add_argument("--no-lowlatency", dest="lowlatency", action="store_false",
                        help="Zenoh's default transport (the clients must use it too)")
    add_zenoh_config_argument(parser)
    parser.add_argument("--seconds", type=float, default=None, help="stop after T seconds (default: until Ctrl-C)")


def main(args: argparse.Namespace) -> int:
    try:
        conf = router_config(listen=args.listen or [], lowlatency=args.lowlatency, config_file=args.zenoh_config)
        session = open_session(conf, what="mrmc router")
    except ZenohConfigError as exc:
        print(f"mrmc router: {exc}", file=sys.stderr)
        return 2
    t_end = None if args.seconds is None else time.monotonic() + args.seconds
    try:
        # One line on stdout when it is up, for scripts and tests that wait for it.
        print(f"router {session.zid()} listening on {conf.get_json('listen/endpoints')}", flush=True)
        with stop_on_signals("router") as stop:
            while not stop.wait(0.2):
                if t_end is not None and time.monotonic() >= t_end:
                    break
    finally:
        session.close()
    return 0
