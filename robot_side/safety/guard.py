"""The guard: rests a real robot when the daemon's heartbeat stops (killed, hung, stopped).

A daemon that is SIGKILLed or hangs cannot release anything: a Nao keeps its stiffness and
its last joint targets. The guard is a separate process beside it (``mrmc robot`` starts one
for NAOqi endpoints; ``mrmc guard`` runs one by hand, e.g. on the robot itself) that holds
its own NAOqi session and watches the daemon's 50 Hz state broadcast over Zenoh: that
broadcast is the heartbeat. Once it has seen one, a silence longer than
``heartbeat_timeout_ms`` makes it put the robot to rest, as the endpoint's ``on_exit`` says:
``ALMotion.rest()`` (crouch, then stiffness off) or ``"release"`` (stiffness off where the
robot stands), having first marked the rest as its own in ALMemory
(``robot_side.endpoints.naoqi.endpoint.REST_MARKER_KEY``). Then it exits.

A daemon that ends normally stops its guard first (SIGTERM: the guard exits without acting)
and rests the robot itself. A daemon that was only stopped (SIGSTOP) and resumes finds, before
it commands anything, that its loop stood still longer than its own guard's timeout, or (a
guard run by hand, which it does not know of) that the robot carries a guard's mark or has
lost its stiffness, and ends with exit code 7 instead of driving the robot the guard has
rested (``robot_side.safety.resume_check``).

The guard is started in its own session (process group), so a Ctrl-C meant for the daemon
does not reach it, and a SIGKILL of the daemon leaves it running.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any

from robot_side.endpoints.protocol import EndpointError
from robot_side.link.transport import Keys, make_config

log = logging.getLogger(__name__)

READY_LINE = "mrmc guard: ready"
_CHECK_S = 0.005
ON_TIMEOUT = ("rest", "release")


@dataclass(frozen=True)
class GuardResult:
    """What a guard did.

    Attributes:
        acted: it put the robot to rest (the heartbeat stopped).
        how: "rest" or "release" when it acted.
        silence_ms: how long the heartbeat had been silent when it acted.
        heartbeats: state broadcasts seen.
        error: why it could not act, if it could not.
    """

    acted: bool
    how: str | None
    silence_ms: float | None
    heartbeats: int
    error: str | None = None

    def to_json(self) -> dict[str, Any]:
        return {"acted": self.acted, "how": self.how, "silence_ms": self.silence_ms,
                "heartbeats": self.heartbeats, "error": self.error}


class _Heartbeat:
    """The newest state broadcast's receipt time; Zenoh's callback only stores it."""

    def __init__(self) -> None:
        self.last_ns: int | None = None
        self.count = 0

    def __call__(self, _sample: Any) -> None:
        self.last_ns = time.monotonic_ns()
        self.count += 1


def _rest_robot(naoqi_url: str, motion: Any, memory: Any, on_timeout: str) -> None:
    from robot_side.endpoints.naoqi.endpoint import REST_MARKER_KEY

    # First the mark, so a daemon that resumes while the rest is under way already sees it.
    try:
        memory.insertData(REST_MARKER_KEY, f"mrmc guard pid {os.getpid()} ({on_timeout})")
    except RuntimeError as exc:
        log.error("guard: cannot mark the rest in ALMemory (%s); resting anyway", exc)
    if on_timeout == "rest":
        motion.rest()
    else:
        motion.setStiffnesses("Body", 0.0)
    log.warning("guard: %s the robot at %s", "rested" if on_timeout == "rest" else "released", naoqi_url)


def run_guard(
    *,
    naoqi_url: str,
    connect: list[str],
    keys: Keys,
    heartbeat_timeout_ms: float = 200.0,
    on_timeout: str = "rest",
    lowlatency: bool = True,
    arm_timeout_s: float = 60.0,
    stop_event: threading.Event | None = None,
    ready: Any = None,
    zenoh_config_file: str | None = None,
) -> GuardResult:
    """Watch ``keys.state`` (via ``connect``) and rest the Nao at ``naoqi_url`` when it goes silent.

    Args:
        naoqi_url: ``naoqi://HOST[:PORT]`` of the robot.
        connect: Zenoh endpoints of the daemon (its listen endpoints).
        keys: the daemon's key expressions (prefix, robot).
        heartbeat_timeout_ms: silence that counts as a dead daemon.
        on_timeout: "rest" (ALMotion.rest()) or "release" (stiffness off).
        lowlatency: Zenoh's low-latency transport, as the daemon's ``[zenoh] lowlatency``.
        arm_timeout_s: give up (error) if no heartbeat is seen within this long.
        stop_event: set it to end the guard without acting (the daemon stops it so).
        ready: called once the NAOqi and Zenoh sessions are open.
        zenoh_config_file: the daemon's Zenoh JSON5 file (TLS, access control), if it has one;
            the guard then connects with it (to ``connect``, listening nowhere).
    """
    import zenoh

    from robot_side.endpoints.naoqi.auth import open_session, resolve_credentials
    from robot_side.endpoints.naoqi.endpoint import import_qi, naoqi_uses_tls, parse_naoqi_url

    if on_timeout not in ON_TIMEOUT:
        raise ValueError(f"on_timeout = {on_timeout!r}: allowed values are {', '.join(ON_TIMEOUT)}")
    host, port = parse_naoqi_url(naoqi_url)
    qi = import_qi()
    tls = naoqi_uses_tls(naoqi_url)
    try:
        # NAOqi 2.9: the daemon hands its credentials down through the environment (never argv).
        qi_session = open_session(qi, url=f"{'tcps' if tls else 'tcp'}://{host}:{port}", tls=tls,
                                  credentials=resolve_credentials() if tls else None, timeout_ms=10000)
    except (EndpointError, ValueError) as exc:
        return GuardResult(False, None, None, 0, f"cannot reach NAOqi at {naoqi_url}: {exc}")
    try:
        motion = qi_session.service("ALMotion")
        memory = qi_session.service("ALMemory")
    except RuntimeError as exc:
        qi_session.close()
        return GuardResult(False, None, None, 0, f"cannot reach NAOqi at {naoqi_url}: {exc}")
    stop = stop_event if stop_event is not None else threading.Event()
    beat = _Heartbeat()
    timeout_ns = int(heartbeat_timeout_ms * 1e6)
    try:
        conf = (make_config(config_file=zenoh_config_file, listen=[], connect=connect) if zenoh_config_file
                else make_config(connect=connect, lowlatency=lowlatency))
        with zenoh.open(conf) as session:
            sub = session.declare_subscriber(keys.state, beat)
            if ready is not None:
                ready()
            t_start = time.monotonic()
            try:
                while not stop.is_set():
                    time.sleep(_CHECK_S)
                    last = beat.last_ns
                    if last is None:
                        if time.monotonic() - t_start > arm_timeout_s:
                            return GuardResult(False, None, None, 0,
                                               f"no heartbeat on {keys.state} within {arm_timeout_s:g} s")
                        continue
                    silence_ns = time.monotonic_ns() - last
                    if silence_ns > timeout_ns:
                        log.error("guard: no heartbeat from the daemon for %.0f ms (> %.0f ms): resting the robot",
                                  silence_ns / 1e6, heartbeat_timeout_ms)
                        try:
                            _rest_robot(naoqi_url, motion, memory, on_timeout)
                        except RuntimeError as exc:
                            return GuardResult(False, on_timeout, silence_ns / 1e6, beat.count,
                                               f"NAOqi refused: {exc}")
                        return GuardResult(True, on_timeout, silence_ns / 1e6, beat.count)
            finally:
                sub.undeclare()
        return GuardResult(False, None, None, beat.count)
    finally:
        qi_session.close()


def _local_endpoint(endpoint: str) -> str:
    """A listen endpoint as a local peer connects to it (``0.0.0.0`` -> ``127.0.0.1``)."""
    proto, _, addr = endpoint.partition("/")
    host, _, port = addr.rpartition(":")
    if host in ("0.0.0.0", "[::]", ""):
        host = "127.0.0.1"
    return f"{proto}/{host}:{port}"


def guard_command(config: Any, *, listen: list[str] | None = None) -> list[str]:
    """The ``mrmc guard`` command line that watches a daemon built from ``config`` (a DaemonConfig)
    listening on ``listen`` (``mrmc robot --listen``; default ``[zenoh] listen``)."""
    on_exit = str(dict(config.endpoint.options).get("on_exit", "rest"))
    cmd = [sys.executable, "-m", "tools.cli", "guard", "--endpoint", config.endpoint.url,
           "--prefix", config.zenoh.prefix, "--robot", config.zenoh.robot,
           "--heartbeat-timeout-ms", str(config.guard.heartbeat_timeout_ms), "--on-timeout", on_exit]
    for ep in (listen if listen is not None else config.zenoh.listen):
        cmd += ["--connect", _local_endpoint(ep)]
    if not config.zenoh.lowlatency:
        cmd.append("--no-lowlatency")
    if getattr(config.zenoh, "config_file", ""):
        cmd += ["--zenoh-config", str(config.zenoh.config_file)]
    return cmd


def guard_environment(config: Any) -> dict[str, str]:
    """The guard's environment: this one, plus NAOqi 2.9 credentials from the config (never on its command line)."""
    from robot_side.endpoints.naoqi.auth import PASSWORD_ENV, TOKEN_ENV, USER_ENV, resolve_credentials

    env = dict(os.environ)
    options = dict(config.endpoint.options)
    creds = resolve_credentials(user=options.get("user"), password=options.get("password"), token=options.get("token"))
    if creds is not None:
        env[USER_ENV] = creds.user
        env.pop(PASSWORD_ENV, None)
        env[TOKEN_ENV] = creds.token
    return env


def start_guard_process(config: Any, *, listen: list[str] | None = None, timeout_s: float = 30.0) -> subprocess.Popen:
    """Start ``mrmc guard`` for a daemon built from ``config``; returns once it is ready."""
    cmd = guard_command(config, listen=listen)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=None, text=True, env=guard_environment(config),
                            start_new_session=True)
    deadline = time.monotonic() + timeout_s
    assert proc.stdout is not None
    line = ""
    # The ready line comes once the guard's NAOqi and Zenoh sessions are open.
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line or line.strip() == READY_LINE:
            break
    if line.strip() != READY_LINE:
        stop_guard_process(proc)
        from robot_side.endpoints.protocol import EndpointError

        raise EndpointError(f"the guard did not start (exit code {proc.returncode}): {' '.join(cmd[2:])}")
    log.info("guard started (pid %d): rests the robot after %.0f ms without a heartbeat",
             proc.pid, config.guard.heartbeat_timeout_ms)
    return proc


def stop_guard_process(proc: subprocess.Popen, *, timeout_s: float = 5.0) -> int:
    """SIGTERM (the guard exits without acting), then SIGKILL if it lingers."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    if proc.stdout is not None:
        proc.stdout.close()
    return proc.returncode
