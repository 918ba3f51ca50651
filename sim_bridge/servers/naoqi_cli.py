"""``mrmc sim naoqi``: serve the simulated Nao as NAOqi services (ALMemory, ALMotion, DCM).

    mrmc sim naoqi [--port 9559] [--bind 127.0.0.1] [--uncertainty none|default] [--seed S]
                   [--tls-port 9503] [--seconds T] [--json]

Then drive it as a real Nao: ``mrmc robot --endpoint naoqi://127.0.0.1:9559``. With
``--tls-port`` it also serves as a NAOqi 2.9 robot does: TLS on that port, and a session only
for the user and password in ``$MRMC_SIM_NAOQI_USER`` (default ``nao``) and
``$MRMC_SIM_NAOQI_PASSWORD`` (``sim_bridge.servers.auth_gate``; libqi's Python bindings cannot
require credentials themselves): ``mrmc robot --endpoint naoqis://127.0.0.1:9503``. It runs until
SIGINT / SIGTERM (or ``--seconds``); with ``--json`` it prints one summary object on exit
(ticks, late/overruns of its 50 Hz stepping, the ground truth: distance walked, fallen).
It listens on loopback unless ``--bind`` (``--host``, the old spelling) names another address;
then one line says so: NAOqi asks no one who connects, and whoever does moves the robot.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys

from robot_side.link.exposure import add_bind_argument, reach_line

log = logging.getLogger(__name__)

SIM_USER_ENV = "MRMC_SIM_NAOQI_USER"
SIM_PASSWORD_ENV = "MRMC_SIM_NAOQI_PASSWORD"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--port", type=int, default=9559, help="TCP port to serve NAOqi on (default 9559, as a Nao)")
    add_bind_argument(parser, what="the NAOqi services", aliases=("--host",))
    parser.add_argument("--uncertainty", choices=("none", "default", "servo", "pushes"), default="none",
                        help="the simulator's uncertainty model (default none, as --endpoint sim)")
    parser.add_argument("--seed", type=int, default=0, help="episode seed")
    parser.add_argument("--tls-port", type=int, default=None,
                        help="also serve NAOqi 2.9's authenticated TLS port here ($MRMC_SIM_NAOQI_PASSWORD)")
    parser.add_argument("--seconds", type=float, default=None, help="stop after T seconds (default: until SIGINT)")
    parser.add_argument("--json", action="store_true", help="print a summary as one JSON object on exit")


def main(args: argparse.Namespace) -> int:
    if not 0 < args.port < 65536:
        print(f"mrmc sim naoqi: --port {args.port}: allowed range is 1 .. 65535", file=sys.stderr)
        return 2
    if args.seconds is not None and not args.seconds > 0:
        print(f"mrmc sim naoqi: --seconds {args.seconds}: must be > 0", file=sys.stderr)
        return 2
    try:
        import qi  # noqa: F401
    except ImportError:
        print("mrmc sim naoqi: libqi's Python bindings are missing: install mrmc[naoqi] (pip install qi)",
              file=sys.stderr)
        return 2
    password = os.environ.get(SIM_PASSWORD_ENV, "")
    if args.tls_port is not None and not (0 < args.tls_port < 65536 and password):
        print(f"mrmc sim naoqi: --tls-port {args.tls_port}: needs a port in 1 .. 65535 and the robot's password in "
              f"${SIM_PASSWORD_ENV}", file=sys.stderr)
        return 2
    from contextlib import nullcontext

    from robot_side.link.stop_signals import stop_on_signals
    from sim_bridge.servers.auth_gate import AuthGate
    from sim_bridge.servers.naoqi import NaoqiSimServer

    try:
        server = NaoqiSimServer(port=args.port, host=args.bind,
                                sim_options={"seed": args.seed, "uncertainty": args.uncertainty})
        with stop_on_signals("NAOqi server") as stop, server:
            line = reach_line(f"NAOqi (port {server.port})", args.bind,
                              risk="with no authentication (anyone there can move the simulated robot)",
                              safely=f"keep the default 127.0.0.1 and use an SSH tunnel instead "
                                     f"(ssh -L {server.port}:127.0.0.1:{server.port} THIS-MACHINE)")
            if line is not None:
                log.warning("%s", line)
            gate = (AuthGate(backend_port=server.port, user=os.environ.get(SIM_USER_ENV, "nao"), token=password,
                             port=args.tls_port, host=args.bind) if args.tls_port is not None else nullcontext())
            with gate:
                log.info("serving; connect with: mrmc robot --endpoint %s%s", server.naoqi_url,
                         f" (NAOqi 2.9: naoqis://{args.bind}:{args.tls_port})" if args.tls_port else "")
                server.wait(args.seconds, stop_event=stop)
            summary = server.summary()
            if args.tls_port is not None:
                summary["tls"] = {"port": args.tls_port, "accepted": gate.accepted, "refused": gate.refused}
    except OSError as exc:
        print(f"mrmc sim naoqi: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"mrmc sim naoqi: {exc}", file=sys.stderr)
        return 1
    log.info("served %d ticks (%d late, %d overruns); distance walked %.3f m%s", summary["ticks"],
             summary.get("late", 0), summary.get("overruns", 0), summary.get("distance_walked_m", 0.0),
             ", fallen" if summary.get("fallen") else "")
    if args.json:
        print(json.dumps(summary))
    return 0
