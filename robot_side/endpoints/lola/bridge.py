"""The LoLA bridge: a small process that owns LoLA's socket and the robot's safety under it.

LoLA sends a sensor map every 12 ms and expects an answer to each; the daemon ticks at
50 Hz in Python, and its pauses (a collection, a slow log write, a SIGSTOP) must never
delay an answer. So :class:`~robot_side.endpoints.lola.endpoint.LolaEndpoint` starts this process,
which does nothing but, for every frame:

1. check the sensor map (``robot_side.endpoints.lola.messages``) and put it in the shared memory
   (``robot_side.endpoints.lola.shared_memory``) for the daemon;
2. answer at once with the current target: the daemon's two newest commands interpolated
   linearly, played one command period late so it always lies *between* two commands it
   has (never extrapolated); until the first command, the measured posture and stiffness.

There is no fall manager under LoLA: whatever the client commands, the robot does. The
bridge therefore owns the safe posture. When no new target has come for more than
``target_timeout_ms`` (the daemon stalled, SIGSTOPped or killed; before its first tick's
command, ``startup_timeout_ms``), or its parent process is gone, or the daemon asks, or
LoLA sends a map that does not check, it stops following targets for good and ramps to the
crouch of ``robot_side.safety.limits.safe_posture`` at ``rest_speed_radps``, then lowers the
stiffness to zero over ``rest_stiffness_s`` (chest LED orange while resting, blue once
rested). A daemon that comes back reads the bridge's state and exits with code 7 (it must not
drive a robot the bridge has rested). Once the robot is rested and the daemon is gone (or
asked it to quit), the bridge closes the socket and exits.

A closed socket, or LoLA silent for ``silence_timeout_ms``, ends the bridge with exit code 3
(the daemon's lost-endpoint code); the daemon sees it on its next tick.

    python -m robot_side.endpoints.lola.bridge --socket /tmp/robocup --link FILE --parent-pid PID
"""

from __future__ import annotations

import argparse
import gc
import logging
import os
import socket
import sys
import time

import numpy as np

from robot_side.endpoints.lola import shared_memory as L
from robot_side.endpoints.lola.messages import (
    CHEST_DRIVING,
    CHEST_RESTED,
    CHEST_RESTING,
    FRAME_PERIOD_S,
    LolaWireError,
    check_sensor_map,
    encode_actuator_map,
    unpacker,
)
from robot_side.endpoints.lola.options import DEFAULT_OPTIONS
from robot_side.nao_model.body import MAX_VELOCITY_RADPS, clamp_to_limits
from robot_side.safety.limits import safe_posture

log = logging.getLogger(__name__)

EXIT_LOST = 3
# Bytes of a map still incomplete this long after they came belong to a truncated map.
TRUNCATED_AFTER_NS = 6_000_000
_ARRIVED_RAD = 1e-3


class Interpolator:
    """The target at a time from the two newest commands, one command period late (no extrapolation)."""

    def __init__(self) -> None:
        self.previous: L.Targets | None = None
        self.latest: L.Targets | None = None

    def update(self, targets: L.Targets | None) -> None:
        if targets is not None and (self.latest is None or targets.count != self.latest.count):
            self.previous, self.latest = self.latest, targets

    def at(self, t_ns: int) -> tuple[np.ndarray, np.ndarray]:
        cur, prev = self.latest, self.previous
        assert cur is not None
        if prev is None:
            return cur.position_rad, cur.stiffness
        span = min(max(cur.t_ns - prev.t_ns, 1_000_000), 100_000_000)
        a = min(1.0, max(0.0, (t_ns - cur.t_ns) / span))
        return (prev.position_rad + a * (cur.position_rad - prev.position_rad),
                prev.stiffness + a * (cur.stiffness - prev.stiffness))


class Bridge:
    """The per-frame logic, apart from the socket (tests drive it frame by frame)."""

    def __init__(self, link: L.LolaLink, *, parent_pid: int | None,
                 target_timeout_ms: float = DEFAULT_OPTIONS.target_timeout_ms,
                 startup_timeout_ms: float = DEFAULT_OPTIONS.startup_timeout_ms,
                 rest_speed_radps: float = DEFAULT_OPTIONS.rest_speed_radps,
                 rest_stiffness_s: float = DEFAULT_OPTIONS.rest_stiffness_s) -> None:
        self.link = link
        self.parent_pid = parent_pid
        self.target_timeout_ns = int(target_timeout_ms * 1e6)
        self.startup_timeout_ns = int(startup_timeout_ms * 1e6)
        self.rest_step_rad = np.minimum(rest_speed_radps, MAX_VELOCITY_RADPS) * FRAME_PERIOD_S
        self.rest_stiffness_frames = max(1, int(round(rest_stiffness_s / FRAME_PERIOD_S)))
        self.interp = Interpolator()
        self.mode = L.STARTING
        self.cause = L.CAUSE_NONE
        self.q: np.ndarray | None = None
        self.k: np.ndarray | None = None
        self._k_rest_from: np.ndarray | None = None
        self._k_frames = 0
        self.goal = safe_posture()
        self.frames = 0
        self.late = 0
        self.malformed = 0
        self.rest_started_ns: int | None = None

    @property
    def parent_alive(self) -> bool:
        return self.parent_pid is None or os.getppid() == self.parent_pid

    def start_rest(self, cause: int, why: str) -> None:
        if self.mode in (L.RESTING, L.RESTED):
            return
        self.mode, self.cause = L.RESTING, cause
        self.rest_started_ns = time.monotonic_ns()
        log.warning("LoLA bridge: %s: ramping to the safe posture, then stiffness off", why)
        self.link.set_state(L.RESTING, cause, why)

    def malformed_frame(self, exc: Exception) -> None:
        self.malformed += 1
        why = f"LoLA sent a sensor map that does not check: {exc}"
        if self.mode in (L.RESTING, L.RESTED):
            log.error("%s", why)
        self.start_rest(L.CAUSE_PROTOCOL, why)

    def answer(self, message: object, t_rx_ns: int) -> bytes:
        """The actuator map for one decoded message (every message gets one)."""
        try:
            smap = check_sensor_map(message)
        except LolaWireError as exc:
            self.malformed_frame(exc)
            smap = None
        if smap is not None:
            self.frames += 1
            self.link.write_sensors(t_rx_ns, self.frames, smap.values)
            if self.q is None:
                self.q = clamp_to_limits(smap.body("Position"))
                self.k = smap.body("Stiffness").copy()
        if self.q is None:
            # Nothing known yet (the first map was bad): answer nothing LoLA would move for.
            return b""
        if self.mode == L.STARTING:
            self.mode = L.DRIVING
            self.link.set_state(L.DRIVING)
        if self.mode == L.DRIVING:
            self._drive(t_rx_ns)
        if self.mode == L.RESTING:
            self._rest_step()
        chest = {L.DRIVING: CHEST_DRIVING, L.RESTING: CHEST_RESTING}.get(self.mode, CHEST_RESTED)
        return encode_actuator_map(self.q, self.k, chest)

    def _drive(self, t_ns: int) -> None:
        if self.link.requested in (L.REQUEST_REST, L.REQUEST_QUIT):
            self.start_rest(L.CAUSE_REQUESTED, "the daemon asked to rest")
            return
        self.interp.update(self.link.read_targets())
        latest = self.interp.latest
        if latest is None:
            # Hold the measured posture until the first command (or rest, if the daemon died first).
            if not self.parent_alive:
                self.start_rest(L.CAUSE_STALLED, "the daemon ended before its first target")
            return
        age_ns = t_ns - latest.t_ns
        timeout_ns = self.target_timeout_ns if latest.armed else self.startup_timeout_ns
        if age_ns > timeout_ns or not self.parent_alive:
            self.start_rest(L.CAUSE_STALLED, f"no target from the daemon for {age_ns / 1e6:.0f} ms "
                                             f"(> {timeout_ns / 1e6:.0f} ms)" if self.parent_alive
                            else "the daemon is gone")
            return
        q, k = self.interp.at(t_ns)
        self.q, self.k = clamp_to_limits(q), np.clip(k, 0.0, 1.0)

    def _rest_step(self) -> None:
        assert self.q is not None and self.k is not None
        if np.max(np.abs(self.q - self.goal)) > _ARRIVED_RAD:
            self.q = clamp_to_limits(self.q + np.clip(self.goal - self.q, -self.rest_step_rad, self.rest_step_rad))
            return
        if self._k_rest_from is None:
            self._k_rest_from = self.k.copy()
        self._k_frames += 1
        a = min(1.0, self._k_frames / self.rest_stiffness_frames)
        self.k = self._k_rest_from * (1.0 - a)
        if a >= 1.0:
            self.mode = L.RESTED
            self.link.set_state(L.RESTED, self.cause, self.link.message)
            log.warning("LoLA bridge: rested (safe posture, stiffness 0) after %.0f ms",
                        (time.monotonic_ns() - (self.rest_started_ns or 0)) / 1e6)

    @property
    def finished(self) -> bool:
        """Rested, and nobody left to tell (the daemon quit or is gone)."""
        return self.mode == L.RESTED and (self.link.requested == L.REQUEST_QUIT or not self.parent_alive)


def _connect(path: str, timeout_s: float) -> socket.socket:
    deadline = time.monotonic() + timeout_s
    last: OSError | None = None
    while True:
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            sock.connect(path)
            return sock
        except OSError as exc:
            sock.close()
            last = exc
            if time.monotonic() >= deadline:
                raise OSError(f"cannot connect to LoLA at {path}: {last.strerror or last}") from last
            time.sleep(0.05)


def _realtime_priority() -> None:
    # On the robot the bridge should preempt the daemon; without the privilege it runs as it is.
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        log.info("LoLA bridge: real-time priority (SCHED_FIFO 10)")
    except (AttributeError, PermissionError, OSError):
        log.debug("LoLA bridge: no real-time priority (not permitted)")


def run_bridge(*, socket_path: str, link_path: str, parent_pid: int | None,
               target_timeout_ms: float = DEFAULT_OPTIONS.target_timeout_ms,
               startup_timeout_ms: float = DEFAULT_OPTIONS.startup_timeout_ms,
               rest_speed_radps: float = DEFAULT_OPTIONS.rest_speed_radps,
               rest_stiffness_s: float = DEFAULT_OPTIONS.rest_stiffness_s,
               connect_timeout_s: float = DEFAULT_OPTIONS.connect_timeout_s,
               silence_timeout_ms: float = DEFAULT_OPTIONS.silence_timeout_ms, linger_s: float = 0.3) -> int:
    """Serve one LoLA connection until the robot is rested and the daemon gone; the exit code."""
    link = L.LolaLink.attach(link_path)
    bridge = Bridge(link, parent_pid=parent_pid, target_timeout_ms=target_timeout_ms,
                    startup_timeout_ms=startup_timeout_ms, rest_speed_radps=rest_speed_radps,
                    rest_stiffness_s=rest_stiffness_s)
    try:
        sock = _connect(socket_path, connect_timeout_s)
    except OSError as exc:
        link.set_state(L.GONE, L.CAUSE_LOST, str(exc))
        log.error("LoLA bridge: %s", exc)
        return EXIT_LOST
    _realtime_priority()
    sock.settimeout(silence_timeout_ms / 1e3)
    reader, fed, partial_since = unpacker(), 0, None
    gc.collect()
    gc.freeze()
    finished_at: float | None = None
    try:
        while True:
            try:
                data = sock.recv(65536)
            except TimeoutError:
                why = f"LoLA at {socket_path} sent nothing for {silence_timeout_ms:.0f} ms"
                break
            except OSError as exc:
                why = f"LoLA socket {socket_path}: {exc}"
                break
            if not data:
                why = f"LoLA closed the socket {socket_path}"
                break
            t_rx = time.monotonic_ns()
            messages: list[object] = []
            buffered = fed - reader.tell()
            if buffered and partial_since is not None and t_rx - partial_since > TRUNCATED_AFTER_NS:
                # LoLA writes each map whole: a part still waiting when the next frame comes was cut short.
                messages.append(LolaWireError(f"a truncated sensor map ({buffered} bytes, then the next frame)"))
                reader, fed = unpacker(), 0
            try:
                reader.feed(data)
                fed += len(data)
                messages.extend(reader)
            except Exception as exc:  # noqa: BLE001 - any undecodable stream is one clear protocol error
                reader, fed = unpacker(), 0  # resynchronise at the next message LoLA sends
                messages.append(LolaWireError(f"not a msgpack map ({type(exc).__name__}: {exc})"))
            partial_since = t_rx if fed - reader.tell() else None
            for message in messages:
                if isinstance(message, LolaWireError):
                    bridge.malformed_frame(message)
                    out = encode_actuator_map(bridge.q, bridge.k, CHEST_RESTING) if bridge.q is not None else b""
                else:
                    out = bridge.answer(message, t_rx)
                if out:
                    sock.sendall(out)
                if time.monotonic_ns() - t_rx > FRAME_PERIOD_S * 1e9:
                    bridge.late += 1
            link.beat(bridge.frames, bridge.late, bridge.malformed)
            if bridge.finished:
                finished_at = finished_at or time.monotonic()
                if time.monotonic() - finished_at >= linger_s:
                    log.info("LoLA bridge: robot rested and the daemon gone; closing the socket")
                    return 0
        # The socket is gone: nothing more can be sent to the robot.
        log.error("LoLA bridge: %s", why)
        link.set_state(L.GONE, L.CAUSE_LOST, why)
        return EXIT_LOST
    finally:
        sock.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m robot_side.endpoints.lola.bridge", description=__doc__.splitlines()[0])
    parser.add_argument("--socket", required=True)
    parser.add_argument("--link", required=True)
    parser.add_argument("--parent-pid", type=int, default=None)
    for name in ("target_timeout_ms", "startup_timeout_ms", "rest_speed_radps", "rest_stiffness_s",
                 "connect_timeout_s", "silence_timeout_ms"):
        parser.add_argument(f"--{name.replace('_', '-')}", type=float, default=getattr(DEFAULT_OPTIONS, name))
    parser.add_argument("-v", "--verbose", action="store_true")
    args = parser.parse_args(argv)
    # Its lines share the daemon's terminal, so they take the commands' one style ("mrmc robot: ...")
    # unless -v, which the endpoint passes on from the daemon's own -v.
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, stream=sys.stderr,
                        format="%(asctime)s %(name)s %(levelname)s: %(message)s" if args.verbose
                        else "mrmc robot: %(message)s")
    return run_bridge(socket_path=args.socket, link_path=args.link, parent_pid=args.parent_pid,
                      target_timeout_ms=args.target_timeout_ms, startup_timeout_ms=args.startup_timeout_ms,
                      rest_speed_radps=args.rest_speed_radps,
                      rest_stiffness_s=args.rest_stiffness_s, connect_timeout_s=args.connect_timeout_s,
                      silence_timeout_ms=args.silence_timeout_ms)


if __name__ == "__main__":
    sys.exit(main())
