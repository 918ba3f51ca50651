"""``mrmc estop``: an E-stop endpoint (the Spot SDK's E-Stop model). It checks in with the robot
every ``--period-ms``; with the daemon's ``[safety] estop_heartbeat_ms`` on, the robot walks
only while an endpoint checks in, and stops (latched) when none has for that long: killing
this process, or losing its link, stops the robot. In a terminal, SPACE sends an emergency
STOP at once and q quits (which also stops a heartbeat-mode robot).

    mrmc estop [--zenoh-config FILE | --connect ENDPOINT] [--robot NAME] [--period-ms 50] [--seconds T]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import select
import sys
import threading
import time

from robot_side.link.stop_signals import stop_on_signals
from robot_side.link.transport import ZenohConfigError, open_session
from robot_side.link.wire import StopCause
from teleop.link_args import add_link_arguments, link_config, link_keys
from teleop.stop_sender import StopSender

log = logging.getLogger("teleop.estop")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "An E-stop endpoint: checks in with the robot; SPACE = STOP, q = quit."
    add_link_arguments(parser)
    parser.add_argument("--period-ms", type=float, default=50.0,
                        help="check-in period (default 50; keep it well under the robot's estop_heartbeat_ms)")
    parser.add_argument("--seconds", type=float, default=None, help="stop after T seconds (default: until q or Ctrl-C)")
    parser.add_argument("--sender-id", type=int, default=None, help="u32 sender id (default random)")
    parser.add_argument("--json", action="store_true", help="print the counters as one JSON object on stdout")


@contextlib.contextmanager
def _keys_from_terminal():
    """Single key presses from stdin when it is a terminal (else: no keys)."""
    if not sys.stdin.isatty():
        yield lambda timeout: None
        return
    import termios
    import tty

    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    tty.setcbreak(fd)

    def read(timeout: float) -> str | None:
        ready, _, _ = select.select([fd], [], [], timeout)
        return sys.stdin.read(1) if ready else None

    try:
        yield read
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


def main(args: argparse.Namespace) -> int:
    if not args.period_ms > 0:
        print("mrmc estop: --period-ms must be > 0", file=sys.stderr)
        return 2
    keys = link_keys(args)
    try:
        session = open_session(link_config(args), what="mrmc estop")
    except ZenohConfigError as exc:
        print(f"mrmc estop: {exc}", file=sys.stderr)
        return 3
    stop = threading.Event()
    period_s = args.period_ms / 1000.0
    t_end = None if args.seconds is None else time.monotonic() + args.seconds
    try:
        sender = StopSender(session, keys, sender_id=args.sender_id)
        log.info("E-stop endpoint %08x: checking in on %s every %.0f ms; SPACE = STOP, q = quit",
                 sender.sender_id, keys.estop, args.period_ms)
        with stop_on_signals("estop", stop), _keys_from_terminal() as read_key:
            next_t = time.monotonic()
            told_stopped = False
            while not stop.is_set() and (t_end is None or time.monotonic() < t_end):
                sender.check_in()
                next_t += period_s
                key = read_key(max(0.0, next_t - time.monotonic()))
                if key == " ":
                    sender.stop(StopCause.ESTOP)
                    log.warning("E-stop: STOP sent")
                elif key in ("q", "Q"):
                    break
                elif key is None:
                    time.sleep(max(0.0, next_t - time.monotonic()))
                state = sender.poll_state()
                if state is not None and state.stopped and not told_stopped:
                    told_stopped = True
                    log.warning("E-stop: the robot reports it is stopped")
        sender.close()
    finally:
        session.close()
    result = {"key": keys.estop, "sender_id": sender.sender_id, "checkins_sent": sender.checkins_sent,
              "stops_sent": sender.stops_sent}
    if args.json:
        print(json.dumps(result))
    else:
        print("estop: " + " ".join(f"{k}={v}" for k, v in result.items()))
    return 0
