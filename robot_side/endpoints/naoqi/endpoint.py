"""``NaoqiEndpoint``: a real Nao (or anything that answers NAOqi's services) behind ``RobotEndpoint``.

``mrmc robot --endpoint naoqi://HOST[:PORT]`` (NAOqi 2.8 and older: plain tcp, default port
9559) or ``naoqis://HOST[:PORT]`` (NAOqi 2.9: TLS, default port 9503, authenticated with the
user and password or token of ``robot_side.endpoints.naoqi.auth``). Per tick it makes ONE
batched ``ALMemory.getListData`` call for the inertial sensors, joint positions and FSRs
(the real keys of ``robot_side.endpoints.protocol``) and sends the joint targets without waiting:

* mode ``"almotion"`` (default): ``ALMotion.setAngles(BODY_JOINT_NAMES, targets,
  fraction_max_speed)`` as an asynchronous call;
* mode ``"dcm"``: a DCM timed command on an alias of the 25 ``Position/Actuator/Value`` keys
  (RHipYawPitch has no motor of its own), ``"ClearAll"``, reached ``dcm_lead_ms`` after it is
  sent, timed on the DCM's clock (offset measured with ``DCM.getTime(0)`` on enter and
  re-measured every few seconds).

Targets are clamped to the joint limits and HipYawPitch mirrored (``clamp_to_limits``)
before they leave. Entering connects, commands the measured posture (so stiffening does not
jump) and ramps the stiffness up over ``stiffness_ramp_s``; leaving ramps it down to zero
(or calls ``ALMotion.rest()``) in ``finally``, and closes the session.

Lost connection: libqi's ``disconnected`` signal, a failed call, or a sensor read that gets
no answer within one period (``call_timeout_ms``) is noticed on that tick. Up to
``missed_ticks_allowed`` consecutive unanswered reads return the previous frame and send
nothing; beyond that, or on any failure, the endpoint stops sending, logs it, and either
raises :class:`~robot_side.endpoints.protocol.EndpointError` (``on_disconnect="exit"``) or reconnects
within ``reconnect_timeout_s`` (``"reconnect"``: it re-enters, i.e. holds the measured
posture and ramps the stiffness up again, and the tick that noticed returns a fresh frame;
the commands that follow approach the controller's targets at ``resume_speed_radps`` at most,
since the controller does not know where the robot stands after the gap).

Rested by another: on enter (and after a reconnect) the endpoint writes its own mark into
ALMemory at :data:`REST_MARKER_KEY`; a guard (``robot_side.safety.guard``) overwrites it before it
rests the robot. :meth:`NaoqiEndpoint.rested_by_other`, asked when the daemon resumes after a
stall, reads that key and the joints' ``Hardness/Actuator/Value`` in one call: another mark,
or a stiffness below half of ``stiffness``, means something else rested the robot.

Each call's latency is measured (``io_stats``) and logged at debug level.

It is a ``RobotEndpoint`` only: a real robot's time passes on its own (no ``step_tick``) and
it has no ground truth. ``qi`` (libqi's Python bindings, ``pip install mrmc[naoqi]``) is
imported on enter.
"""

from __future__ import annotations

import logging
import math
import os
import secrets
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

import numpy as np

from robot_side.common.validation import check_fields, one_of, ranged
from robot_side.endpoints.protocol import (
    ACCELEROMETER_KEYS,
    BATTERY_CHARGE_KEY,
    FSR_KEYS,
    GYROSCOPE_KEYS,
    JOINT_POSITION_KEYS,
    JOINT_TEMPERATURE_KEYS,
    TORSO_ANGLE_KEYS,
    EndpointError,
    SensorFrame,
)
from robot_side.nao_model.body import BODY_JOINT_NAMES, HIP_YAW_PITCH_SLAVE, clamp_to_limits
from robot_side.endpoints.naoqi.auth import open_session, resolve_credentials
from robot_side.common.stats import percentiles

log = logging.getLogger(__name__)

DEFAULT_PORT = 9559
# NAOqi 2.9's authenticated TLS port.
DEFAULT_TLS_PORT = 9503
MODES = ("almotion", "dcm")
ON_DISCONNECT = ("exit", "reconnect")
ON_EXIT = ("release", "rest")
# One batched read per tick, in this order.
SENSOR_KEYS: tuple[str, ...] = ACCELEROMETER_KEYS + GYROSCOPE_KEYS + TORSO_ANGLE_KEYS + JOINT_POSITION_KEYS + FSR_KEYS
_N_JOINTS = len(BODY_JOINT_NAMES)
_SLICES = {"acc": slice(0, 3), "gyr": slice(3, 6), "ang": slice(6, 8), "q": slice(8, 8 + _N_JOINTS),
           "fsr": slice(8 + _N_JOINTS, 16 + _N_JOINTS)}
DCM_ALIAS = "mrmc_joint_positions"
DCM_JOINTS = tuple(n for n in BODY_JOINT_NAMES if n != HIP_YAW_PITCH_SLAVE)
_DCM_INDEX = np.array([BODY_JOINT_NAMES.index(n) for n in DCM_JOINTS])
_DCM_RESYNC_S = 5.0
# Who last took charge of the robot's rest: this endpoint's mark, or a guard's (ALMemory key).
REST_MARKER_KEY = "mrmc/RestedBy"
HARDNESS_KEYS = tuple(f"Device/SubDeviceList/{n}/Hardness/Actuator/Value" for n in DCM_JOINTS)
_RAMP_STEP_S = 0.05

QI_MISSING = "NaoqiEndpoint needs libqi's Python bindings: install mrmc[naoqi] (pip install 'qi>=3.1')"


def naoqi_uses_tls(url: str) -> bool:
    """``naoqis://`` (NAOqi 2.9: TLS and credentials) rather than ``naoqi://`` (2.8: plain tcp)."""
    return url == "naoqis" or url.startswith("naoqis://")


def parse_naoqi_url(url: str) -> tuple[str, int]:
    """``naoqi[s]://HOST[:PORT]`` -> (host, port); bare ``naoqi`` / ``naoqis`` means this machine (on the robot)."""
    tls = naoqi_uses_tls(url)
    scheme, default_port = ("naoqis", DEFAULT_TLS_PORT) if tls else ("naoqi", DEFAULT_PORT)
    if url == scheme:
        return "127.0.0.1", default_port
    parts = urlsplit(url)
    if parts.scheme != scheme or not parts.hostname or parts.path not in ("", "/"):
        raise ValueError(f"url {url!r}: expected {scheme}://HOST[:PORT]")
    if parts.username is not None or parts.password is not None:
        raise ValueError(f"url {scheme}://...@{parts.hostname}: no credentials in the URL (a command line is visible "
                         f"to every user of the machine); set $MRMC_NAOQI_PASSWORD or [endpoint.options] password")
    try:
        port = parts.port
    except ValueError:
        port = 0
    if port is None:
        return parts.hostname, default_port
    if not 1 <= port <= 65535:
        raise ValueError(f"url {url!r}: the port must be a number in 1..65535 ({scheme}://HOST[:PORT])")
    return parts.hostname, port


def quiet_libqi(qi: Any, *, debug: bool = False) -> None:
    """Silence libqi's own console log (its warnings and errors too, when debugging).

    libqi prints its log lines on *stdout* (not stderr), which would break the one JSON object
    a ``--json`` command prints; this package logs every failure itself through ``logging``.
    Call before the first ``qi.Session()``.
    """
    qi.logging.setLevel(qi.logging.WARNING if debug else qi.logging.SILENT)


def import_qi() -> Any:
    """``qi``, quietened (see :func:`quiet_libqi`); EndpointError naming the extra when missing."""
    try:
        import qi
    except ImportError as exc:
        raise EndpointError(QI_MISSING) from exc
    quiet_libqi(qi, debug=log.isEnabledFor(logging.DEBUG))
    return qi


class IoStats:
    """Round-trip times (ms) of the endpoint's calls: the last one and percentiles over a window.

    Reads are ``ALMemory.getListData``; writes are ``setAngles`` / ``setAlias``, timed from the
    call to libqi's reply (their futures' callbacks), so a write's time is known a little
    after the tick that sent it.
    """

    def __init__(self, window: int = 3000) -> None:
        self.read_ms: deque[float] = deque(maxlen=window)
        self.write_ms: deque[float] = deque(maxlen=window)
        self.last_read_ms = math.nan
        self.last_write_ms = math.nan
        self.reads = 0
        self.writes = 0
        self.commands_sent = 0
        self.missed_reads = 0
        self.late_writes = 0
        self.failed_writes = 0

    def record_read(self, ms: float) -> None:
        self.last_read_ms = ms
        self.read_ms.append(ms)
        self.reads += 1

    def record_write(self, ms: float) -> None:
        # Called from a libqi thread: deque.append is atomic.
        self.last_write_ms = ms
        self.write_ms.append(ms)
        self.writes += 1

    def report(self) -> dict[str, Any]:
        """JSON-able: last and percentiles of reads and writes, and the miss counters."""
        def last(v: float) -> float | None:
            return None if math.isnan(v) else v

        return {
            "read_ms": {"last": last(self.last_read_ms), **percentiles(self.read_ms)},
            "write_ms": {"last": last(self.last_write_ms), **percentiles(self.write_ms)},
            "reads": self.reads, "writes": self.writes, "commands_sent": self.commands_sent,
            "missed_reads": self.missed_reads,
            "late_writes": self.late_writes, "failed_writes": self.failed_writes,
        }


@dataclass(frozen=True)
class NaoqiOptions:
    """A NAOqi endpoint's options (``[endpoint.options]`` with a naoqi url): default and range once.

    Attributes (see the module docstring for what each does):
        mode: "almotion" (``ALMotion.setAngles``) or "dcm" (DCM timed commands).
        fraction_max_speed: ``setAngles``' speed fraction (almotion mode).
        stiffness: the stiffness once entered (NAOqi's 0 .. 1).
        stiffness_ramp_s: entering ramps the stiffness up over this; leaving, down.
        on_exit: "rest" (``ALMotion.rest()``) or "release" (stiffness to zero where it stands).
        on_disconnect: "exit" (an EndpointError) or "reconnect" (within ``reconnect_timeout_s``).
        reconnect_timeout_s: how long a reconnect may take.
        call_timeout_ms: a sensor read unanswered this long has missed its tick (None: one period).
        missed_ticks_allowed: unanswered reads in a row that return the previous frame.
        connect_timeout_s: how long connecting may take.
        dcm_lead_ms: a DCM command is reached this long after it is sent (None: one period).
        resume_speed_radps: after a reconnect the commands approach the controller's at most this fast.
        period_s: the endpoint's control period (``RobotEndpoint.period_s``).
    """

    mode: str = one_of("almotion", MODES)
    fraction_max_speed: float = ranged(1.0, 0.0, 1.0, "fraction", low_open=True)
    stiffness: float = ranged(1.0, 0.0, 1.0, "NAOqi stiffness")
    stiffness_ramp_s: float = ranged(0.5, 0.0, 10.0, "s")
    on_exit: str = one_of("rest", ON_EXIT)
    on_disconnect: str = one_of("exit", ON_DISCONNECT)
    reconnect_timeout_s: float = ranged(10.0, 0.0, 600.0, "s", low_open=True)
    call_timeout_ms: float | None = ranged(None, 1.0, 10000.0, "ms, none: one period", optional=True)
    missed_ticks_allowed: int = ranged(5, 0, 50, "ticks")
    connect_timeout_s: float = ranged(5.0, 0.0, 60.0, "s", low_open=True)
    dcm_lead_ms: float | None = ranged(None, 0.0, 1000.0, "ms, none: one period", optional=True)
    resume_speed_radps: float = ranged(1.0, 0.01, 10.0, "rad/s")
    period_s: float = ranged(0.02, 0.001, 0.1, "s")

    def __post_init__(self) -> None:
        check_fields(self, owner="")  # the daemon's config names [endpoint.options] before the key


_DEFAULT = NaoqiOptions()


class NaoqiEndpoint:
    """A Nao over NAOqi (libqi): RobotEndpoint; see the module docstring for the behaviour."""

    joint_names = BODY_JOINT_NAMES

    def __init__(
        self,
        *,
        url: str = f"naoqi://127.0.0.1:{DEFAULT_PORT}",
        mode: str = _DEFAULT.mode,
        fraction_max_speed: float = _DEFAULT.fraction_max_speed,
        stiffness: float = _DEFAULT.stiffness,
        stiffness_ramp_s: float = _DEFAULT.stiffness_ramp_s,
        on_exit: str = _DEFAULT.on_exit,
        on_disconnect: str = _DEFAULT.on_disconnect,
        reconnect_timeout_s: float = _DEFAULT.reconnect_timeout_s,
        call_timeout_ms: float | None = _DEFAULT.call_timeout_ms,
        missed_ticks_allowed: int = _DEFAULT.missed_ticks_allowed,
        connect_timeout_s: float = _DEFAULT.connect_timeout_s,
        dcm_lead_ms: float | None = _DEFAULT.dcm_lead_ms,
        resume_speed_radps: float = _DEFAULT.resume_speed_radps,
        period_s: float = _DEFAULT.period_s,
        user: str | None = None,
        password: str | None = None,
        token: str | None = None,
    ) -> None:
        self.host, self.port = parse_naoqi_url(url)
        self.url = url
        self.tls = naoqi_uses_tls(url)
        # NAOqi 2.9: from the environment or the config, never the command line (robot_side.endpoints.naoqi.auth).
        self.credentials = resolve_credentials(user=user, password=password, token=token)
        options = NaoqiOptions(
            mode=mode, fraction_max_speed=float(fraction_max_speed), stiffness=float(stiffness),
            stiffness_ramp_s=float(stiffness_ramp_s), on_exit=on_exit, on_disconnect=on_disconnect,
            reconnect_timeout_s=float(reconnect_timeout_s),
            call_timeout_ms=None if call_timeout_ms is None else float(call_timeout_ms),
            missed_ticks_allowed=int(missed_ticks_allowed), connect_timeout_s=float(connect_timeout_s),
            dcm_lead_ms=None if dcm_lead_ms is None else float(dcm_lead_ms),
            resume_speed_radps=float(resume_speed_radps), period_s=float(period_s))
        self.options = options
        self.period_s = options.period_s
        # One period by default: a read that has not come back by then has missed its tick.
        self.call_timeout_ms = options.call_timeout_ms if options.call_timeout_ms is not None else self.period_s * 1e3
        self.dcm_lead_ms = options.dcm_lead_ms if options.dcm_lead_ms is not None else self.period_s * 1e3
        self.io_stats = IoStats()
        self.reconnects = 0
        self._qi: Any = None
        self._session: Any = None
        self._memory: Any = None
        self._motion: Any = None
        self._dcm: Any = None
        self._disconnected = threading.Event()
        self._connected = False
        self._entered = False
        self._last_frame: SensorFrame | None = None
        self._missed_in_row = 0
        self._skip_command = False
        self._rested = False
        self._write_future: Any = None
        self._write_error: str | None = None
        # After a reconnect: the last target sent, from which commands are rate-limited until
        # they have caught up with what the controller asks (None: not resuming).
        self._resume_from: np.ndarray | None = None
        self._dcm_offset_ms = 0.0
        self._dcm_sync_future: Any = None
        self._dcm_sync_result: float | None = None
        self._dcm_next_sync_s = 0.0
        self._keys = list(SENSOR_KEYS)
        self._names = list(BODY_JOINT_NAMES)
        self._marker = ""

    @property
    def qi_url(self) -> str:
        return f"{'tcps' if self.tls else 'tcp'}://{self.host}:{self.port}"

    @property
    def connected(self) -> bool:
        return self._connected and not self._disconnected.is_set()

    # -- lifetime -----------------------------------------------------------------------
    def __enter__(self) -> NaoqiEndpoint:
        if self._entered:
            raise EndpointError("NaoqiEndpoint is already entered")
        self._qi = import_qi()
        try:
            self._open()
            self._start_control()
        except BaseException:
            self._close_session()
            raise
        self._entered = True
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if self.connected and self._rested:
                log.info("NAOqi: already rested (safe posture); nothing more to release")
            elif self.connected:
                self._release()
            elif self._session is not None or self._entered:
                log.error(
                    "NAOqi at %s is unreachable: stiffness NOT released; the Nao keeps its last stiffness and "
                    "joint targets (its own fall manager stays on)", self.qi_url)
        except Exception as exc:  # noqa: BLE001 - releasing must not mask the session close below
            log.error("releasing the Nao's stiffness failed: %s", exc)
        finally:
            self._close_session()
            if self._entered:
                self._log_io_summary()
            self._entered = False

    def _log_io_summary(self) -> None:
        r = self.io_stats.report()

        def fmt(d: dict) -> str:
            return "n/a" if d["p50"] is None else f"p50 {d['p50']:.2f} ms, p99 {d['p99']:.2f} ms, max {d['max']:.2f} ms"

        log.info("NAOqi I/O: reads %d (%s), commands %d (%s); missed reads %d, late commands %d, failed %d",
                 r["reads"], fmt(r["read_ms"]), r["writes"], fmt(r["write_ms"]), r["missed_reads"],
                 r["late_writes"], r["failed_writes"])

    def _open(self) -> None:
        qi = self._qi
        self._disconnected.clear()
        timeout_ms = int(self.options.connect_timeout_s * 1000)
        session = open_session(qi, url=self.qi_url, tls=self.tls, credentials=self.credentials, timeout_ms=timeout_ms)
        self._session = session
        try:
            session.disconnected.connect(self._on_disconnected)
            self._memory = session.service("ALMemory", _async=True).value(timeout_ms)
            self._motion = session.service("ALMotion", _async=True).value(timeout_ms)
            if self.options.mode == "dcm":
                self._dcm = session.service("DCM", _async=True).value(timeout_ms)
        except RuntimeError as exc:
            raise EndpointError(f"cannot reach NAOqi at {self.qi_url} (ALMemory, ALMotion"
                                f"{', DCM' if self.options.mode == 'dcm' else ''}): {exc}") from exc
        self._connected = True
        names = tuple(self._call(self._motion.getBodyNames, "Body"))
        if names != BODY_JOINT_NAMES:
            raise EndpointError(
                f"ALMotion.getBodyNames('Body') at {self.qi_url} is {list(names)}; this endpoint drives a Nao H25 "
                f"V5/V6 with hands ({len(BODY_JOINT_NAMES)} joints in robot_side.nao_model.body order)")
        log.info("connected to NAOqi at %s (mode %s)", self.qi_url, self.options.mode)

    def _call(self, method: Any, *args: Any, timeout_s: float | None = None) -> Any:
        # Setup/teardown calls: generous timeout, failures as EndpointError.
        ms = int((timeout_s if timeout_s is not None else self.options.connect_timeout_s) * 1000)
        try:
            return method(*args, _async=True).value(ms)
        except RuntimeError as exc:
            raise EndpointError(f"NAOqi call failed at {self.qi_url}: {exc}") from exc

    def _start_control(self) -> None:
        """Hold the measured posture, then ramp the stiffness up (on enter and after a reconnect)."""
        self._missed_in_row = 0
        self._skip_command = False
        self._write_future = None
        self._write_error = None
        self._resume_from = None
        self._rested = False
        frame = self._read_frame(timeout_ms=self.options.connect_timeout_s * 1000)
        if frame is None:
            raise EndpointError(f"ALMemory at {self.qi_url} did not answer within {self.options.connect_timeout_s} s")
        hold = clamp_to_limits(np.asarray(frame.joint_positions_rad, dtype=float))
        if self.options.mode == "dcm":
            self._call(self._dcm.createAlias, [DCM_ALIAS, [f"Device/SubDeviceList/{n}/Position/Actuator/Value"
                                                          for n in DCM_JOINTS]])
            self._sync_dcm_clock()
        self._send(hold, wait=True)
        current = self._call(self._motion.getStiffnesses, "Body")
        self._ramp_stiffness(float(np.max(current)) if len(current) else 0.0, self.options.stiffness)
        self._marker = f"mrmc robot pid {os.getpid()} {secrets.token_hex(4)}"
        self._call(self._memory.insertData, REST_MARKER_KEY, self._marker)
        self._last_frame = frame

    def _ramp_stiffness(self, start: float, goal: float) -> None:
        # Already there (e.g. a robot left stiff): one call, no ramp.
        steps = 1 if abs(goal - start) < 1e-3 else max(1, int(round(self.options.stiffness_ramp_s / _RAMP_STEP_S)))
        for i in range(1, steps + 1):
            self._call(self._motion.setStiffnesses, "Body", float(start + (goal - start) * i / steps))
            if i < steps:
                time.sleep(_RAMP_STEP_S)
        log.info("stiffness %.2f -> %.2f over %.2f s", start, goal, self.options.stiffness_ramp_s)

    def _release(self) -> None:
        self._wait_write()
        if self.options.on_exit == "rest":
            self._call(self._motion.rest, timeout_s=max(10.0, self.options.connect_timeout_s))
            log.info("ALMotion.rest(): crouched, stiffness off")
            return
        current = self._call(self._motion.getStiffnesses, "Body")
        self._ramp_stiffness(float(np.max(current)) if len(current) else self.options.stiffness, 0.0)

    def rest(self) -> None:
        """The safe posture, NAOqi's way: ``ALMotion.rest()`` (crouch, then stiffness off).

        ``robot_side.safety.safe_posture`` calls it on every failure path; leaving the endpoint
        afterwards releases nothing more.
        """
        self._require_entered()
        if not self.connected:
            raise EndpointError(f"NAOqi at {self.qi_url} is unreachable: the robot cannot be rested")
        self._wait_write()
        self._call(self._motion.rest, timeout_s=max(10.0, self.options.connect_timeout_s))
        self._rested = True
        log.info("ALMotion.rest(): crouched, stiffness off (safe posture)")

    def rested_by_other(self) -> str | None:
        """See :class:`robot_side.endpoints.protocol.RestWatch`: one ALMemory read, waited for ten periods at
        most (it comes after a stall, when a loaded machine answers late: that is no rest)."""
        self._require_entered()
        if self._rested:
            return None
        if not self.connected:
            return "the NAOqi link is down"
        timeout_ms = max(self.call_timeout_ms, 10e3 * self.period_s)
        fut = self._memory.getListData([REST_MARKER_KEY, *HARDNESS_KEYS], _async=True)
        try:
            values = fut.value(int(timeout_ms))
        except RuntimeError:
            return f"ALMemory did not answer the rest check within {timeout_ms:.0f} ms"
        marker, hardness = values[0], [float(h) for h in values[1:] if h is not None]
        if marker != self._marker:
            return f"the robot was rested by another ({REST_MARKER_KEY} = {marker!r})"
        if hardness and max(hardness) < 0.5 * self.options.stiffness:
            return f"its stiffness dropped to {max(hardness):.2f} (this daemon set {self.options.stiffness:.2f})"
        return None

    def leave_as_rested(self) -> None:
        self._rested = True
        log.warning("NAOqi: the robot was rested by another; commanding and releasing nothing")

    def _wait_write(self) -> None:
        fut = self._write_future
        if fut is not None:
            try:
                fut.wait(int(self.call_timeout_ms))
            except RuntimeError:
                pass

    def _close_session(self) -> None:
        session, self._session = self._session, None
        self._connected = False
        self._memory = self._motion = self._dcm = None
        self._write_future = self._dcm_sync_future = None
        if session is not None:
            try:
                session.close()
            except RuntimeError as exc:
                log.debug("closing the NAOqi session: %s", exc)

    def _on_disconnected(self, reason: Any) -> None:
        # libqi thread: only hand the fact over.
        self._disconnected.set()

    # -- DCM clock ----------------------------------------------------------------------
    @staticmethod
    def _local_ms() -> float:
        return time.perf_counter_ns() / 1e6

    def _sync_dcm_clock(self) -> None:
        best = None
        for _ in range(3):
            t0 = self._local_ms()
            dcm_ms = float(self._call(self._dcm.getTime, 0))
            t1 = self._local_ms()
            if best is None or t1 - t0 < best[0]:
                best = (t1 - t0, dcm_ms - 0.5 * (t0 + t1))
        self._dcm_offset_ms = best[1]
        self._dcm_next_sync_s = time.monotonic() + _DCM_RESYNC_S
        log.debug("DCM clock offset %.1f ms (round trip %.2f ms)", best[1], best[0])

    def _maybe_resync_dcm(self) -> None:
        fut = self._dcm_sync_future
        if fut is not None and fut.isFinished():
            self._dcm_sync_future = None
            if not fut.hasError() and self._dcm_sync_result is not None:
                self._dcm_offset_ms = self._dcm_sync_result
        if fut is None and time.monotonic() >= self._dcm_next_sync_s:
            self._dcm_next_sync_s = time.monotonic() + _DCM_RESYNC_S
            self._dcm_sync_result = None
            t0 = self._local_ms()

            def done(f: Any, t0: float = t0) -> None:
                if not f.hasError():
                    t1 = self._local_ms()
                    self._dcm_sync_result = float(f.value()) - 0.5 * (t0 + t1)

            self._dcm_sync_future = self._dcm.getTime(0, _async=True)
            self._dcm_sync_future.addCallback(done)

    # -- per tick -----------------------------------------------------------------------
    def _read_frame(self, *, timeout_ms: float) -> SensorFrame | None:
        """One batched read; None if it timed out; EndpointError-free (raises RuntimeError on failure)."""
        t0 = time.perf_counter_ns()
        fut = self._memory.getListData(self._keys, _async=True)
        try:
            values = fut.value(int(max(1, timeout_ms)))
        except RuntimeError:
            # The wait gave up: unanswered in time, unless the call itself failed. (The answer
            # may land between the timeout and this check: still a missed read, not a failure.)
            if not (fut.isFinished() and fut.hasError()):
                return None
            raise
        ms = (time.perf_counter_ns() - t0) / 1e6
        self.io_stats.record_read(ms)
        log.debug("ALMemory.getListData(%d keys): %.2f ms", len(self._keys), ms)
        if len(values) != len(self._keys):
            raise RuntimeError(f"ALMemory.getListData returned {len(values)} values for {len(self._keys)} keys")
        # A key ALMemory has no value for comes back as None: NaN here, named in missing_keys,
        # so the daemon's sensor-fault check counts it rather than reading it as a number.
        missing = tuple(k for k, x in zip(self._keys, values) if x is None)
        v = np.array([math.nan if x is None else x for x in values], dtype=float)
        return SensorFrame(
            t_mono_ns=time.monotonic_ns(),
            accelerometer_mps2=v[_SLICES["acc"]].copy(),
            gyroscope_radps=v[_SLICES["gyr"]].copy(),
            torso_angle_rad=v[_SLICES["ang"]].copy(),
            joint_positions_rad=v[_SLICES["q"]].copy(),
            fsr_kg=v[_SLICES["fsr"]].copy(),
            missing_keys=missing,
        )

    def _require_entered(self) -> None:
        if not self._entered:
            raise EndpointError("NaoqiEndpoint used outside its 'with' block")

    def _require_connected(self) -> None:
        self._require_entered()
        if not self.connected or self._memory is None:
            raise EndpointError(f"NAOqi at {self.qi_url} is not connected")

    def read_sensors(self) -> SensorFrame:
        self._require_entered()
        if self._disconnected.is_set() or not self._connected:
            return self._lost("libqi reports the session disconnected")
        if self._write_error is not None:
            return self._lost(self._write_error)
        try:
            frame = self._read_frame(timeout_ms=self.call_timeout_ms)
        except (RuntimeError, ValueError) as exc:
            return self._lost(f"ALMemory.getListData failed: {exc}")
        if frame is None:
            self._missed_in_row += 1
            self.io_stats.missed_reads += 1
            if self._disconnected.is_set():
                return self._lost("libqi reports the session disconnected")
            if self._missed_in_row > self.options.missed_ticks_allowed or self._last_frame is None:
                return self._lost(f"ALMemory.getListData unanswered within {self.call_timeout_ms:.0f} ms, "
                                  f"{self._missed_in_row} ticks in a row")
            log.warning("ALMemory.getListData unanswered within %.0f ms (%d in a row): repeating the last frame, "
                        "not sending this tick", self.call_timeout_ms, self._missed_in_row)
            self._skip_command = True
            return self._last_frame
        self._missed_in_row = 0
        self._last_frame = frame
        return frame

    def command_joints(self, targets_rad: np.ndarray) -> None:
        self._require_entered()
        t = np.asarray(targets_rad, dtype=float)
        if t.shape != (_N_JOINTS,) or not np.all(np.isfinite(t)):
            raise EndpointError(f"joint targets must be finite with shape ({_N_JOINTS},), got {t.shape}")
        if self._rested:
            return  # at rest (its own rest() or another's): nothing moves it again
        if not self.connected or self._skip_command:
            # Nothing goes out on a stale frame or a lost link; the Nao holds its last targets.
            self._skip_command = False
            return
        prev = self._write_future
        if prev is not None and not prev.isFinished():
            self.io_stats.late_writes += 1
            log.warning("the previous joint command is still unanswered after a tick")
        q = clamp_to_limits(t)
        if self._resume_from is not None:
            # The controller does not know the robot was away: its target may be far from where
            # the robot now stands, so approach it gently.
            step = self.options.resume_speed_radps * self.period_s
            q = clamp_to_limits(self._resume_from + np.clip(q - self._resume_from, -step, step))
            self._resume_from = None if np.allclose(q, clamp_to_limits(t), atol=1e-6) else q
        self._send(q, wait=False)

    def _send(self, q: np.ndarray, *, wait: bool) -> None:
        t0 = time.perf_counter_ns()
        if self.options.mode == "almotion":
            fut = self._motion.setAngles(self._names, [float(x) for x in q], self.options.fraction_max_speed,
                                         _async=True)
        else:
            self._maybe_resync_dcm()
            at_ms = int(round(self._local_ms() + self._dcm_offset_ms + self.dcm_lead_ms))
            per_key = [[[float(x), at_ms]] for x in q[_DCM_INDEX]]
            fut = self._dcm.setAlias([DCM_ALIAS, "ClearAll", "time-mixed", per_key], _async=True)

        def done(f: Any, t0: int = t0) -> None:
            # libqi thread: record and hand over only.
            if f.hasError():
                self.io_stats.failed_writes += 1
                self._write_error = f"joint command failed: {f.error()}"
            else:
                ms = (time.perf_counter_ns() - t0) / 1e6
                self.io_stats.record_write(ms)

        fut.addCallback(done)
        self.io_stats.commands_sent += 1
        self._write_future = fut
        if wait:
            try:
                fut.value(int(self.options.connect_timeout_s * 1000))
            except RuntimeError as exc:
                raise EndpointError(f"joint command to {self.qi_url} failed: {exc}") from exc
        if log.isEnabledFor(logging.DEBUG) and not math.isnan(self.io_stats.last_write_ms):
            log.debug("last joint command round trip: %.2f ms", self.io_stats.last_write_ms)

    # -- optional abilities (mrmc robot check) -------------------------------------------
    def body_status(self) -> dict[str, Any]:
        """Battery charge, joint temperatures and stiffnesses, and whether ALMotion's fall manager is on."""
        self._require_connected()
        values = self._call(self._memory.getListData, [BATTERY_CHARGE_KEY, *JOINT_TEMPERATURE_KEYS])
        stiffness = self._call(self._motion.getStiffnesses, "Body")
        fall_manager = self._call(self._motion.getFallManagerEnabled)
        return {"battery_charge": math.nan if values[0] is None else float(values[0]),
                "temperature_c": np.array([math.nan if v is None else float(v) for v in values[1:]]),
                "stiffness": np.asarray(stiffness, dtype=float), "fall_manager": bool(fall_manager)}

    def set_joint_stiffness(self, stiffness: np.ndarray) -> None:
        """(26,) stiffnesses 0..1 through ALMotion.setStiffnesses."""
        self._require_connected()
        k = np.asarray(stiffness, dtype=float)
        if k.shape != (_N_JOINTS,) or not np.all((k >= 0.0) & (k <= 1.0)):
            raise EndpointError(f"stiffness must be ({_N_JOINTS},) values in 0..1")
        self._call(self._motion.setStiffnesses, self._names, [float(v) for v in k])

    # -- lost connection ----------------------------------------------------------------
    def _lost(self, reason: str) -> SensorFrame:
        self._connected = False
        log.error("NAOqi connection to %s lost: %s; stopped sending joint commands", self.qi_url, reason)
        self._close_session()
        if self.options.on_disconnect == "exit":
            raise EndpointError(f"lost the NAOqi connection to {self.qi_url}: {reason}")
        t0 = time.monotonic()
        deadline = t0 + self.options.reconnect_timeout_s
        last = reason
        while time.monotonic() < deadline:
            try:
                self._open()
                self._start_control()
            except (EndpointError, RuntimeError) as exc:
                last = str(exc)
                self._close_session()
                time.sleep(0.25)
                continue
            self.reconnects += 1
            self._resume_from = clamp_to_limits(np.asarray(self._last_frame.joint_positions_rad, dtype=float))
            log.warning("reconnected to NAOqi at %s after %.1f s (reconnect #%d); stiffness ramped up again",
                        self.qi_url, time.monotonic() - t0, self.reconnects)
            assert self._last_frame is not None
            return self._last_frame
        raise EndpointError(f"lost the NAOqi connection to {self.qi_url} and could not reconnect within "
                            f"{self.options.reconnect_timeout_s} s: {last}")
