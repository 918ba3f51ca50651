"""A daemon session in this process with a scripted teacher as a separate ``mrmc teleop`` process.

The shape of ``mrmc demo`` and ``mrmc bench loop``: both need the real path (a second
process streaming over Zenoh on loopback at 1 kHz) with the daemon measured in-process.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robot_side.config import DaemonConfig, EndpointConfig, LogConfig, ZenohConfig, load_config
from robot_side.link.transport import loopback_endpoint
from robot_side.recording.viewer import ViewerOptions

log = logging.getLogger("mrmc.session")

_TELEOP_GRACE_S = 5.0


@dataclass(frozen=True)
class ScriptedSession:
    summary: Any  # robot_side.run_summary.DaemonSummary
    teacher: dict[str, Any]
    teacher_exit_code: int


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def loopback_config(*, endpoint_url: str, port: int, base: DaemonConfig | None = None) -> DaemonConfig:
    """The default daemon config on ``endpoint_url``, listening on loopback ``port``."""
    config = base or load_config()
    return dataclasses.replace(
        config,
        endpoint=EndpointConfig(url=endpoint_url),
        zenoh=ZenohConfig(config.zenoh.prefix, config.zenoh.robot, (loopback_endpoint(port),), ()),
    )


def _stop_process(proc: subprocess.Popen, name: str) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=_TELEOP_GRACE_S)
        except subprocess.TimeoutExpired:
            log.warning("%s did not exit on SIGINT; killing it", name)
            proc.kill()
            proc.wait()
    return proc.returncode


def _when_ticking(port: int, config: DaemonConfig, start: Any, done: threading.Event, *,
                  timeout_s: float = 60.0) -> None:
    """Call ``start()`` once the daemon on loopback ``port`` broadcasts its state (or after
    ``timeout_s``); never once ``done`` is set (the daemon ended first)."""
    import zenoh

    from robot_side.link.transport import Keys, make_config

    ticking = threading.Event()
    with zenoh.open(make_config(connect=[loopback_endpoint(port)])) as session:
        sub = session.declare_subscriber(Keys(config.zenoh.prefix, config.zenoh.robot).state,
                                         lambda _sample: ticking.set())
        deadline = time.monotonic() + timeout_s
        while not (ticking.is_set() or done.is_set()) and time.monotonic() < deadline:
            time.sleep(0.02)
        sub.undeclare()
    if not done.is_set():
        start()


def add_zenoh_config_arguments(parser: Any) -> None:
    """``--zenoh-config`` (the daemon's) and ``--teacher-zenoh-config`` (the teleop's), e.g.
    ``robot.json5`` and ``<teacher>.json5`` from ``mrmc keys init``: the session then runs over
    the link they describe (mutual TLS, access control, a router) at their endpoints."""
    parser.add_argument("--zenoh-config", metavar="ROBOT.json5", default=None,
                        help="the daemon's Zenoh configuration (default: loopback TCP on a free port)")
    parser.add_argument("--teacher-zenoh-config", metavar="TEACHER.json5", default=None,
                        help="the scripted teacher's Zenoh configuration (needed with --zenoh-config)")


def zenoh_configs_from(args: Any) -> tuple[str, str] | None:
    """(robot, teacher) configuration files from the arguments, or None; ValueError if only one."""
    robot, teacher = args.zenoh_config, args.teacher_zenoh_config
    if (robot is None) != (teacher is None):
        raise ValueError("--zenoh-config and --teacher-zenoh-config go together (the daemon's and the teacher's)")
    return None if robot is None else (robot, teacher)


def run_scripted_session(
    *, seconds: float, endpoint_url: str = "sim", record_path: Path | None = None,
    rate_hz: float = 1000.0, script: str | None = None, stop_event: threading.Event | None = None,
    zenoh_configs: tuple[str, str] | None = None, viewer: ViewerOptions = ViewerOptions(),
    log_config: LogConfig | None = None,
) -> ScriptedSession:
    """Run the daemon for ``seconds`` (or until ``stop_event``) while ``mrmc teleop --device scripted``
    streams to it (over loopback TCP on a free port, or over the link ``zenoh_configs`` =
    (robot, teacher) configuration files describe).

    ``viewer``: live viewers besides ``record_path``; ``log_config``: the daemon's ``[log]``
    (default: the shipped config's).
    """
    from robot_side.daemon import run_daemon

    port = free_tcp_port()
    config = loopback_config(endpoint_url=endpoint_url, port=port)
    if log_config is not None:
        config = dataclasses.replace(config, log=log_config)
    link = ["--connect", loopback_endpoint(port)]
    if zenoh_configs is not None:
        config = dataclasses.replace(config, zenoh=dataclasses.replace(config.zenoh, config_file=zenoh_configs[0]))
        link = ["--zenoh-config", zenoh_configs[1]]
    cmd = [
        sys.executable, "-m", "tools.cli", "teleop", "--device", "scripted", *link,
        "--seconds", str(seconds + 10.0), "--rate-hz", str(rate_hz), "--view", "none", "--json",
        # It starts before the daemon here (which may take seconds to load its endpoint).
        "--wait-robot-s", "60",
    ]
    if script:
        cmd += ["--script", script]
    with tempfile.TemporaryFile("w+") as out:
        started: list[subprocess.Popen] = []

        def start_teacher() -> None:
            log.debug("starting the scripted teacher: %s", " ".join(cmd[2:]))
            started.append(subprocess.Popen(cmd, stdout=out, stderr=sys.stderr, env=dict(os.environ)))

        done = threading.Event()
        if zenoh_configs is None:
            # On loopback the teacher starts once the robot's state is on the wire: started before
            # the daemon's seconds of loading, it rightly warns that no robot answers.
            waiter = threading.Thread(target=_when_ticking, args=(port, config, start_teacher, done), daemon=True)
            waiter.start()
        else:
            waiter = None
            start_teacher()
        try:
            summary = run_daemon(config, seconds=seconds, record_path=record_path, stop_event=stop_event,
                                 viewer=viewer)
        finally:
            done.set()
            if waiter is not None:
                waiter.join()
            rc = _stop_process(started[0], "mrmc teleop") if started else -1
        out.seek(0)
        text = out.read()
    try:
        counters = json.loads(text) if text.strip() else {}
    except json.JSONDecodeError:
        log.warning("the teacher's counters are not JSON: %r", text[:200])
        counters = {}
    return ScriptedSession(summary, counters, rc)
