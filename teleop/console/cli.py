"""``mrmc console``: the teacher console for the task domains (thesis fig. 6.7).

Examples::

    mrmc console --task obstacle                      # connect to a task robot on loopback
    mrmc console --task dribble --connect tcp/10.0.0.5:7447
    mrmc console --task obstacle --demo --resolution high --seconds 2 --screenshot console.png --json
    mrmc console --task obstacle --robot nao2 --mode client --connect tcp/10.0.0.1:7447   # one of a team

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

from robot_side.link import task_wire as tw
from robot_side.common.lazy import resolve
from robot_side.link.transport import (
    DEFAULT_PORT,
    ZenohConfigError,
    add_session_arguments,
    command_line_config,
    loopback_endpoint,
    open_session,
    session_keys,
)
from teleop.link_args import add_mode_argument

log = logging.getLogger("teleop.console")

# The sample robot of --demo is the robot side's; named, not imported, so the console depends
# on the task domains only through robot_side.link.task_wire.
SAMPLE_ROBOT = "robot_side.tasks.console_link:SampleRobot"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "The teacher console: see the robot's decision, send correct/elaborate commands."
    parser.add_argument("--task", choices=tw.TASKS, default=tw.TASK_OBSTACLE, help="task domain (default obstacle)")
    add_session_arguments(parser, listens=False,
                          connect_help=f"Zenoh endpoint to connect to (repeatable; default "
                                       f"{loopback_endpoint(DEFAULT_PORT)}; none with --demo)")
    add_mode_argument(parser)
    parser.add_argument("--seconds", type=float, default=None, help="stop after T seconds (default: until closed)")
    parser.add_argument("--screenshot", metavar="PNG", default=None, help="save the last frame as a PNG on exit")
    parser.add_argument("--demo", action="store_true", help="run a sample task robot in this process")
    parser.add_argument("--resolution", choices=tw.RESOLUTION_NAMES, default="low",
                        help="--demo: the sample decision's resolution (default low)")
    parser.add_argument("--db-dir", default=None,
                        help="--demo: where the sample robot stores commands (default: a temp dir)")
    parser.add_argument("--speak", action="store_true", help="--demo: announce decisions with espeak-ng if installed")
    parser.add_argument("--json", action="store_true", help="print the counters as one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    from teleop.console.app import ConsoleApp

    keys = session_keys(args)
    connect = list(args.connect or ([] if args.demo else [loopback_endpoint(DEFAULT_PORT)]))
    result: dict = {"task": args.task}
    with ExitStack() as stack:
        try:
            session = open_session(command_line_config(args.zenoh_config, listen=args.listen, connect=args.connect,
                                                       default_connect=connect, mode=args.mode), what="console")
        except ZenohConfigError as exc:
            print(f"mrmc console: {exc}", file=sys.stderr)
            return 2
        stack.callback(session.close)
        robot = None
        if args.demo:
            folder = args.db_dir or stack.enter_context(tempfile.TemporaryDirectory(prefix="mrmc-console-"))
            robot = stack.enter_context(resolve(SAMPLE_ROBOT, what="sample robot")(
                session, keys, task=args.task, folder=folder, resolution=tw.RESOLUTION_NAMES.index(args.resolution),
                speech=args.speak))
        app = stack.enter_context(ConsoleApp(task=args.task, session=session, keys=keys))
        if robot is not None:
            # Same process: the sample robot re-broadcasts its decision each frame and takes commands.
            orig_step = app.step

            def step():
                robot.publish()
                sent = orig_step()
                robot.collect()
                return sent
            app.step = step  # type: ignore[method-assign]
        log.info("console for %s on %s (connect %s, listen %s)", args.task, keys.state, connect, args.listen or [])
        counters = app.run(seconds=args.seconds)
        if args.screenshot:
            app.poll_state()
            result["screenshot"] = app.save_screenshot(args.screenshot)
        result.update(counters.as_dict(), robot=keys.robot, robots_heard=sorted(app.robots_heard))
        if robot is not None:
            result["demo_robot"] = robot.summary()
    if args.json:
        print(json.dumps(result), file=sys.stdout)
    return 0
