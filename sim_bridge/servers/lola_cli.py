"""``mrmc sim lola``: serve the simulated Nao over LoLA's protocol (Unix socket, msgpack, 83.33 Hz).

    mrmc sim lola [--socket /tmp/robocup] [--uncertainty none|default] [--seed S] [--seconds T]
                  [--record-commands OUT.npz] [--realtime] [--json]

Then drive it as a Nao V6 under LoLA: ``mrmc robot --endpoint lola:///PATH`` (``lola`` alone
is ``/tmp/robocup``). It runs until SIGINT / SIGTERM (or ``--seconds``); ``--record-commands``
saves every frame's send time, answer latency and the positions and stiffnesses it applied;
``--json`` prints one summary on exit (frames, answers late / missed, wrong maps, clients).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

from robot_side.endpoints.lola.messages import DEFAULT_SOCKET_PATH

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--socket", default=DEFAULT_SOCKET_PATH,
                        help=f"Unix socket to serve LoLA on (default {DEFAULT_SOCKET_PATH}, as a Nao V6)")
    parser.add_argument("--uncertainty", choices=("none", "default", "servo", "pushes"), default="none",
                        help="the simulator's uncertainty model (default none, as --endpoint sim)")
    parser.add_argument("--seed", type=int, default=0, help="episode seed")
    parser.add_argument("--seconds", type=float, default=None, help="stop after T seconds (default: until SIGINT)")
    parser.add_argument("--record-commands", metavar="OUT.npz", help="save every frame's answer and applied command")
    parser.add_argument("--realtime", action="store_true",
                        help="run the 12 ms loop at real-time priority (SCHED_FIFO, as a robot's LoLA; if permitted)")
    parser.add_argument("--json", action="store_true", help="print a summary as one JSON object on exit")


def main(args: argparse.Namespace) -> int:
    if args.seconds is not None and not args.seconds > 0:
        print(f"mrmc sim lola: --seconds {args.seconds}: must be > 0", file=sys.stderr)
        return 2
    if not args.socket.startswith("/") or len(args.socket.encode()) > 107:
        print(f"mrmc sim lola: --socket {args.socket}: an absolute path of at most 107 bytes", file=sys.stderr)
        return 2
    from robot_side.link.stop_signals import stop_on_signals
    from sim_bridge.servers.lola import LolaSimServer

    try:
        server = LolaSimServer(socket_path=args.socket, record_path=args.record_commands, realtime=args.realtime,
                               sim_options={"seed": args.seed, "uncertainty": args.uncertainty})
        with stop_on_signals("LoLA server") as stop, server:
            log.info("serving; connect with: mrmc robot --endpoint lola://%s", args.socket)
            server.wait(args.seconds, stop_event=stop)
            summary = server.summary()
    except OSError as exc:
        print(f"mrmc sim lola: --socket {args.socket}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"mrmc sim lola: {exc}", file=sys.stderr)
        return 1
    log.info("served %d frames: %d answers (%d late, %d missed), %d wrong maps, %d clients", summary["frames"],
             summary["answers"], summary["late_answers"], summary["missed_answers"], summary["wrong_maps"],
             summary["clients"])
    if args.json:
        print(json.dumps(summary))
    return 0
