"""``mrmc``: the single front door to every process of the stack.

Subcommands come from an explicit table of lazy ``module`` paths; each module provides
``add_arguments(parser)`` and ``main(args) -> int``. Nothing is imported until its
subcommand runs, so ``mrmc teleop`` never pays for PyBullet and vice versa.
Progress and logs go to stderr; a ``--json`` result is the only thing on stdout.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys

# (command words) -> (module, one-line help). Nested commands share their first word.
COMMANDS: dict[tuple[str, ...], tuple[str, str]] = {
    ("demo",): ("tools.ops.demo", "the main job: simulated Nao, daemon, scripted teacher over Zenoh"),
    ("teleop",): ("teleop.cli", "stream a teacher's corrections from a device over Zenoh"),
    ("console",): ("teleop.console.cli", "the teacher console for the task domains (thesis fig. 6.7)"),
    ("robot",): ("robot_side.cli", "the robot-side 50 Hz daemon"),
    ("stop",): ("teleop.stop_cli", "emergency STOP: the robot goes to its safe posture and stays there"),
    ("estop",): ("teleop.estop_cli", "an E-stop endpoint: checks in with the robot; space = STOP"),
    ("router",): ("tools.ops.router", "a Zenoh router (zenoh's own library) for client-mode deployments"),
    ("keys", "init"): ("tools.ops.keys", "a CA, robot and teacher certificates, Zenoh mutual-TLS + ACL configs"),
    ("guard",): ("robot_side.safety.guard_cli", "rest a Nao when the daemon's heartbeat stops"),
    ("walk", "capture"): ("sim_bridge.walk_capture_cli", "capture an open-loop walk cycle from the engine"),
    ("walk", "run"): ("sim_bridge.episodes_cli", "walk episodes: distance before falling"),
    ("walk", "advise"): ("robot_side.walk.advice_cli", "apply advice operators (A-OPI) to a walk cycle"),
    ("sim", "snapshot"): ("sim_bridge.snapshot_cli", "render the simulated Nao to a PNG"),
    ("sim", "naoqi"): ("sim_bridge.servers.naoqi_cli", "serve the simulated Nao as NAOqi services"),
    ("sim", "lola"): ("sim_bridge.servers.lola_cli", "serve the simulated Nao over LoLA's socket (83.33 Hz)"),
    ("task",): ("robot_side.tasks.live_cli", "run a task domain live: decisions to the teacher console over Zenoh"),
    ("review",): ("tools.review.cli", "offline review of a session .rrd: summary and plots"),
    ("fit",): ("tools.fit.cli", "fit a correction policy from session logs"),
    ("body", "check"): ("tools.review.body_check", "check a recording's 3D Nao against the project's forward kinematics"),
    ("log", "repair"): ("tools.logs.repair", "a copy of a truncated or damaged .rrd that the viewer opens"),
    ("export",): ("tools.review.export", "sessions as a LeRobot dataset (v3.0) or plain Parquet tables"),
    ("bench", "transport"): ("tools.bench.transport", "Zenoh vs raw UDP latency and loss"),
    ("bench", "loop"): ("tools.bench.loop", "the daemon's tick timing under a 1 kHz stream"),
    ("bench", "sim"): ("tools.bench.sim", "real-time factor of the simulated Nao"),
    ("bench", "policy"): ("tools.bench.policy", "per-query cost of the correction policies"),
    ("bench", "naoqi"): ("tools.bench.naoqi", "NAOqi endpoint per-tick I/O cost"),
    ("bench", "lola"): ("tools.bench.lola", "LoLA bridge: per-frame answer latency, shared-memory cost"),
    ("bench", "viewer"): ("tools.bench.viewer", "a live Rerun viewer: tick frames received and wall-time cost"),
    ("bench", "reader"): ("tools.bench.reader", "what Rerun's readers and mrmc's recover from damaged .rrd copies"),
    ("bench", "soak"): ("tools.bench.soak", "the daemon for N minutes: resident-memory slope, .rrd growth"),
    ("bench", "fleet"): ("tools.bench.fleet", "a team through one router: N daemons, N 1 kHz teachers, loss, latency, wrong-teacher ticks"),
    ("bench", "faults"): ("tools.bench.faults", "teacher loss, a stalled link, hostile bytes: measured from outside"),
    ("experiment", "dribble"): ("tools.experiments.dribble", "reproduce thesis table 5.1: M vs M+C dribbling"),
    ("experiment", "obstacle"): ("tools.experiments.obstacle", "reproduce thesis table 6.1, figure 7.4 and table 7.1"),
    ("experiment", "walk"): ("tools.experiments.walk", "reproduce thesis figure 4.17 in simulation"),
    ("experiment", "teacher"): ("tools.experiments.teacher", "what the scripted walk teacher adds over its cycle alone"),
    ("experiment", "diagnose"): ("tools.experiments.diagnosis", "why learned walk corrections fall short: validation seeds"),
    ("experiment", "world"): ("tools.experiments.world", "calibration checks of the walking world on the open loop"),
}


class CommandFormatter(logging.Formatter):
    """Log lines in the commands' one error style, ``mrmc <command>: <message>``.

    No time, logger name or level, and no traceback (the exception's own line is in the message
    where it matters); ``-v`` gives all of them back. A message that already starts with the
    command's name ("teleop: ...") is not prefixed twice.
    """

    def __init__(self, prog: str) -> None:
        super().__init__()
        self.prog = prog

    def format(self, record: logging.LogRecord) -> str:
        message = record.getMessage()
        for prefix in (f"{self.prog}: ", f"{self.prog.split()[-1]}: "):
            if message.startswith(prefix):
                message = message[len(prefix):]
                break
        return f"{self.prog}: {message}"


def reason(exc: BaseException) -> str:
    """An exception as the ``<what>: <why>`` of a command's error line, without Python's reprs.

    ``[Errno 2] No such file or directory: 'x.rrd'`` reads ``x.rrd: no such file or directory``.
    """
    if isinstance(exc, OSError) and exc.strerror:
        why = exc.strerror[0].lower() + exc.strerror[1:]
        return f"{exc.filename}: {why}" if exc.filename is not None else why
    return str(exc)


def configure_logging(prog: str, *, verbose: bool) -> None:
    """stderr logging for one command: its own style, or ``-v``'s timestamps, levels and tracebacks."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s: %(message)s") if verbose
                         else CommandFormatter(prog))
    root = logging.getLogger()
    if not root.handlers:  # a caller (a test's log capture) that set up logging keeps it
        root.addHandler(handler)
    root.setLevel(logging.DEBUG if verbose else logging.INFO)


def _build_parser(argv: list[str]) -> tuple[argparse.ArgumentParser, argparse.ArgumentParser | None]:
    parser = argparse.ArgumentParser(prog="mrmc", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging on stderr")
    top = parser.add_subparsers(dest="command", metavar="COMMAND")
    groups: dict[str, argparse._SubParsersAction] = {}
    words = [w for w in argv if not w.startswith("-")]
    chosen = None
    for path, (module_name, help_text) in COMMANDS.items():
        if len(path) == 1:
            sub = top.add_parser(path[0], help=help_text, description=help_text)
        else:
            if path[0] not in groups:
                group = top.add_parser(path[0], help=f"{path[0]} commands")
                groups[path[0]] = group.add_subparsers(dest=f"{path[0]}_command", metavar="SUBCOMMAND")
            sub = groups[path[0]].add_parser(path[1], help=help_text, description=help_text)
        # Import only the module the command line names.
        if tuple(words[: len(path)]) == path:
            module = importlib.import_module(module_name)
            module.add_arguments(sub)
            sub.set_defaults(_main=module.main)
            chosen = sub
    return parser, chosen


# The variables OpenBLAS reads for its thread count, in its order of precedence.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def one_blas_thread() -> None:
    """One BLAS thread per process, unless the user chose a count: set before numpy loads.

    mrmc's matrices are small (a policy's few thousand points, 3 x 3 rotations), and after a
    threaded product OpenBLAS's idle threads spin on the CPU for a while: on two cores they took
    about a tenth of an experiment's CPU time from the physics of the other worker (and would
    take it from a 50 Hz tick). Parallel work is the job runner's, one process per core; the
    processes it starts inherit the setting. Results are the same either way.
    """
    if not any(os.environ.get(v) for v in BLAS_THREAD_VARIABLES):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    one_blas_thread()
    try:
        parser, chosen = _build_parser(argv)
    except KeyboardInterrupt:
        # A Ctrl-C while the command's module still loads (a slow machine, a group's SIGINT that
        # reaches a child as it starts): the same quiet exit as a Ctrl-C while it runs.
        return 130
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        # The subcommand's own usage, not the top level's: `mrmc demo --bogus` shows demo's options.
        (chosen or parser).error(f"unrecognized arguments: {' '.join(unknown)}")
    configure_logging(chosen.prog if chosen is not None else "mrmc", verbose=args.verbose)
    run = getattr(args, "_main", None)
    if run is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(run(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
