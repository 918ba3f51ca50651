"""``mrmc stop``: emergency STOP. The robot commands its safe posture on its next tick and
applies nothing (no correction, no advice, no policy) until its daemon is restarted.

    mrmc stop [--zenoh-config FILE | --connect ENDPOINT] [--robot NAME] [--wait-s 5] [--json]

It sends the STOP, then waits up to ``--wait-s`` for the robot's state broadcast to confirm
it; exit 0 when confirmed, 1 when no confirmation came although the link was up (the STOP may
still have arrived: check the robot), 2 for bad options, 3 when no session opened or it never
reached anyone ("not confirmed: no link": the STOP went nowhere).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time

from robot_side.link.transport import ZenohConfigError, has_link, open_session
from teleop.link_args import add_link_arguments, link_config, link_keys
from teleop.stop_sender import StopSender

log = logging.getLogger("teleop.stop")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "Emergency STOP: the robot goes to its safe posture and stays there until restarted."
    add_link_arguments(parser)
    parser.add_argument("--wait-s", type=float, default=5.0,
                        help="wait this long for the robot to confirm (default 5; a NAOqi rest() takes seconds)")
    parser.add_argument("--sender-id", type=int, default=None, help="u32 sender id (default random)")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    keys = link_keys(args)
    try:
        conf = link_config(args)
    except ZenohConfigError as exc:
        print(f"mrmc stop: {exc}", file=sys.stderr)
        return 2
    try:
        session = open_session(conf, what="mrmc stop")
    except ZenohConfigError as exc:
        print(f"mrmc stop: {exc}", file=sys.stderr)
        return 3
    try:
        sender = StopSender(session, keys, sender_id=args.sender_id)
        # Give a fresh session a moment to reach the robot before the first copy goes out.
        t_end = time.monotonic() + max(0.0, args.wait_s)
        confirmed = None
        linked = False
        next_send = time.monotonic() + 0.2
        while time.monotonic() < t_end:
            now = time.monotonic()
            linked = linked or has_link(session)
            if now >= next_send:
                sender.stop()
                next_send = now + 0.5
            state = sender.poll_state()
            if state is not None and state.stopped:
                confirmed = state
                break
            time.sleep(0.01)
        if sender.stops_sent == 0:
            sender.stop()
        linked = linked or has_link(session)
        sender.close()
    finally:
        session.close()
    result = {"key": keys.stop, "sender_id": sender.sender_id, "stops_sent": sender.stops_sent,
              "confirmed": confirmed is not None, "linked": linked,
              "robot_tick": None if confirmed is None else confirmed.tick,
              "stopped_by": None if confirmed is None else confirmed.stopped_by}
    if args.json:
        print(json.dumps(result))
    elif confirmed is not None:
        by = "" if confirmed.stopped_by is None else f" (stopped by {confirmed.stopped_by:08x})"
        print(f"mrmc stop: the robot confirms the STOP at tick {confirmed.tick}{by}")
    elif not linked:
        print(f"mrmc stop: not confirmed: no link: no Zenoh peer or router was reached within {args.wait_s} s "
              "(is the robot daemon running, on this host and port?)", file=sys.stderr)
    else:
        print(f"mrmc stop: STOP sent on {keys.stop}, but no robot state confirmed it within {args.wait_s} s")
    if confirmed is not None:
        return 0
    return 1 if linked else 3
