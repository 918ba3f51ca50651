"""``mrmc console``: the teacher console for the task domains (thesis fig. 6.7).

Examples::

    mrmc console --task obstacle                      # connect to a task robot on loopback
    mrmc console --task dribble --connect tcp/10.0.0.5:7447
    mrmc console --task obstacle --demo --resolution high --seconds 2 --screenshot console.png --json

``--demo`` runs a sample robot in the same process (it publishes one decision and stores
the commands it gets under ``--db-dir``), so the console can be tried without a robot.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import tempfile
from contextlib import ExitStack

from robot_side.transport import (
    DEFAULT_PORT,
    DEFAULT_PREFIX,
    DEFAULT_ROBOT,
    Keys,
    ZenohConfigError,
    add_zenoh_config_argument,
    command_line_config,
    loopback_endpoint,
    open_session,
    zenoh_endpoint_argument,
)
from teleop.console import state_codec as sc

log = logging.getLogger("teleop.console")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "The teacher console: see the robot's decision, send correct/elaborate commands."
    parser.add_argument("--task", choices=sc.TASKS, default=sc.TASK_OBSTACLE, help="task domain (default obstacle)")
    parser.add_argument("--connect", action="append", default=None, metavar="ENDPOINT", type=zenoh_endpoint_argument,
                        help=f"Zenoh endpoint to connect to (repeatable; default {loopback_endpoint(DEFAULT_PORT)}; "
                             "none with --demo)")
    parser.add_argument("--listen", action="append", default=None, metavar="ENDPOINT", type=zenoh_endpoint_argument,
                        help="Zenoh endpoint to listen on (repeatable; default none)")
    add_zenoh_config_argument(parser)
    parser.add_argument("--robot", default=DEFAULT_ROBOT,
                        help=f"robot name in the key expressions (default {DEFAULT_ROBOT})")
    parser.add_argument("--prefix", default=DEFAULT_PREFIX, help=f"key expression prefix (default {DEFAULT_PREFIX})")
    parser.add_argument("--seconds", type=float, default=None, help="stop after T seconds (default: until closed)")
    parser.add_argument("--screenshot", metavar="PNG", default=None, help="save the last frame as a PNG on exit")
    parser.add_argument("--demo", action="store_true", help="run a sample task robot in this process")
    parser.add_argument("--resolution", choices=sc.RESOLUTION_NAMES, default="low",
                        help="--demo: the sample decision's resolution (default low)")
    parser.add_argument("--db-dir", default=None,
                        help="--demo: where the sample robot stores commands (default: a temp dir)")
    parser.add_argument("--speak", action="store_true", help="--demo: announce decisions with espeak-ng if installed")
    parser.add_argument("--json", action="store_true", help="print the counters as one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    from teleop.console.app import ConsoleApp

    keys = Keys(args.prefix, args.robot)
    connect = list(args.connect or ([] if args.demo else [loopback_endpoint(DEFAULT_PORT)]))
    result: dict = {"task": args.task}
    with ExitStack() as stack:
        try:
            session = open_session(command_line_config(args.zenoh_config, listen=args.listen, connect=args.connect,
                                                       default_connect=connect), what="console")
        except ZenohConfigError as exc:
            print(f"mrmc console: {exc}", file=sys.stderr)
            return 2
        stack.callback(session.close)
        link = None
        if args.demo:
            from teleop.console.robot_link import (
                TaskRobotLink,
                open_task_databases,
                sample_decision,
            )

            folder = args.db_dir or stack.enter_context(tempfile.TemporaryDirectory(prefix="mrmc-console-"))
            dbs = stack.enter_context(open_task_databases(folder, args.task))
            link = stack.enter_context(TaskRobotLink(session, keys, task=args.task, databases=dbs,
                                                     session_id="console-demo", speech=args.speak))
            demo = sample_decision(args.task, resolution=sc.RESOLUTION_NAMES.index(args.resolution))
        app = stack.enter_context(ConsoleApp(task=args.task, session=session, keys=keys))
        if link is not None:
            # Same process: the sample robot re-broadcasts its decision each frame and takes commands.
            stored: list = []
            orig_step = app.step

            def step():
                link.publish(demo)
                sent = orig_step()
                stored.extend(link.poll())
                return sent
            app.step = step  # type: ignore[method-assign]
        log.info("console for %s on %s (connect %s, listen %s)", args.task, keys.state, connect, args.listen or [])
        counters = app.run(seconds=args.seconds)
        if args.screenshot:
            app.poll_state()
            result["screenshot"] = app.save_screenshot(args.screenshot)
        result.update(counters.as_dict())
        if link is not None:
            result["demo_robot"] = link.counters.as_dict() | {
                "stored": [{"kind": r.kind, "resolution": r.command.resolution} for r in stored if r.accepted]}
    if args.json:
        print(json.dumps(result), file=sys.stdout)
    return 0
