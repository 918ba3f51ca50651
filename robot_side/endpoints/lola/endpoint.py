"""``LolaEndpoint``: a Nao V6 under LoLA (RoboCup SPL's way) behind ``RobotEndpoint``.

``mrmc robot --endpoint lola`` (socket ``/tmp/robocup``) or ``lola:///PATH``. The socket is
not opened here: entering starts a LoLA bridge process (``robot_side.endpoints.lola.bridge``) that owns
it, answers every 12 ms frame on time and owns the safe posture; this endpoint and the
bridge share one small memory map (``robot_side.endpoints.lola.shared_memory``). Per tick, ``read_sensors``
copies the newest sensor map and ``command_joints`` writes the new targets; neither waits.

Entering: the bridge connects, the first sensor map arrives, then the measured posture is
commanded and the stiffness ramped from what LoLA reports to ``stiffness`` over
``stiffness_ramp_s``. Until the daemon's first ``command_joints`` (its set-up after entering
and a full garbage collection hold the interpreter for longer than 100 ms), the bridge
allows ``startup_timeout_ms`` between targets; from then on ``target_timeout_ms``. Leaving
(and :meth:`rest`, the failure paths' safe posture): the bridge ramps to the crouch and
lowers the stiffness to zero, then closes the socket.

What ``read_sensors`` raises:

* :class:`~robot_side.endpoints.protocol.EndpointStalled` when the bridge has rested the robot because
  targets stopped for more than ``target_timeout_ms`` (this daemon stood still: it must exit
  with code 7 and not drive the robot again);
* :class:`~robot_side.endpoints.protocol.EndpointError` when LoLA closed the socket or fell silent,
  when it sent a map that does not check (the bridge rests the robot), when the bridge
  process is gone, or when the newest frame is older than ``stale_frame_ms``.

Optional abilities: :meth:`body_status` (battery, temperatures, currents, stiffnesses of
the newest map; LoLA has no fall manager) and :meth:`set_joint_stiffness`.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import time
from typing import Any

import numpy as np

from robot_side.endpoints.lola import shared_memory as L
from robot_side.endpoints.protocol import EndpointError, EndpointStalled, SensorFrame
from robot_side.endpoints.lola.messages import DEFAULT_SOCKET_PATH, SensorMap
from robot_side.endpoints.lola.options import DEFAULT_OPTIONS as _DEFAULT, LolaOptions
from robot_side.nao_model.body import BODY_JOINT_NAMES, clamp_to_limits

log = logging.getLogger(__name__)

_N = len(BODY_JOINT_NAMES)
_RAMP_STEP_S = 0.02


def parse_lola_url(url: str) -> str:
    """``lola`` -> ``/tmp/robocup``; ``lola:///PATH`` -> ``/PATH``."""
    if url == "lola":
        return DEFAULT_SOCKET_PATH
    prefix = "lola://"
    if not url.startswith(prefix) or not url[len(prefix):].startswith("/") or len(url) <= len(prefix) + 1:
        raise ValueError(f"url {url!r}: expected lola or lola:///PATH (an absolute socket path)")
    return url[len(prefix):]




class LolaEndpoint:
    """A Nao V6 over LoLA through a bridge process: RobotEndpoint (see the module docstring)."""

    joint_names = BODY_JOINT_NAMES

    def __init__(
        self,
        *,
        url: str = "lola",
        stiffness: float = _DEFAULT.stiffness,
        stiffness_ramp_s: float = _DEFAULT.stiffness_ramp_s,
        target_timeout_ms: float = _DEFAULT.target_timeout_ms,
        startup_timeout_ms: float = _DEFAULT.startup_timeout_ms,
        rest_speed_radps: float = _DEFAULT.rest_speed_radps,
        rest_stiffness_s: float = _DEFAULT.rest_stiffness_s,
        connect_timeout_s: float = _DEFAULT.connect_timeout_s,
        silence_timeout_ms: float = _DEFAULT.silence_timeout_ms,
        stale_frame_ms: float = _DEFAULT.stale_frame_ms,
        period_s: float = _DEFAULT.period_s,
    ) -> None:
        self.socket_path = parse_lola_url(url)
        self.url = url
        options = LolaOptions(
            stiffness=float(stiffness), stiffness_ramp_s=float(stiffness_ramp_s),
            target_timeout_ms=float(target_timeout_ms), startup_timeout_ms=float(startup_timeout_ms),
            rest_speed_radps=float(rest_speed_radps), rest_stiffness_s=float(rest_stiffness_s),
            connect_timeout_s=float(connect_timeout_s), silence_timeout_ms=float(silence_timeout_ms),
            stale_frame_ms=float(stale_frame_ms), period_s=float(period_s))
        self.options = options
        self.period_s = options.period_s
        self._link: L.LolaLink | None = None
        self._bridge: subprocess.Popen | None = None
        self._stiffness_body = np.zeros(_N)
        self._last_target: np.ndarray | None = None
        self._last_sensors: L.Sensors | None = None
        self._rested = False
        self.bridge_exit_code: int | None = None
        # False until the daemon's first command: the bridge allows startup_timeout_ms before it.
        self._armed = False

    # -- lifetime -----------------------------------------------------------------------
    def __enter__(self) -> LolaEndpoint:
        if self._bridge is not None:
            raise EndpointError("LolaEndpoint is already entered")
        self._rested = False
        self._armed = False
        self._last_sensors = None
        self._link = L.LolaLink.create()
        cmd = [sys.executable, "-m", "robot_side.endpoints.lola.bridge", "--socket", self.socket_path,
               "--link", self._link.path, "--parent-pid", str(os.getpid()),
               "--target-timeout-ms", str(self.options.target_timeout_ms),
               "--startup-timeout-ms", str(self.options.startup_timeout_ms),
               "--rest-speed-radps", str(self.options.rest_speed_radps),
               "--rest-stiffness-s", str(self.options.rest_stiffness_s),
               "--connect-timeout-s", str(self.options.connect_timeout_s),
               "--silence-timeout-ms", str(self.options.silence_timeout_ms)]
        if logging.getLogger().isEnabledFor(logging.DEBUG):
            cmd.append("-v")  # the daemon's -v: the bridge's lines with their time and level too
        # Its own session: a Ctrl-C meant for the daemon must not reach the bridge mid-ramp.
        self._bridge = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                        start_new_session=True, env=dict(os.environ))
        try:
            sensors = self._wait_first_frame()
            self._start_control(sensors)
        except BaseException:
            self._shut_bridge()
            raise
        log.info("LoLA at %s: bridge pid %d driving (stiffness %.2f)", self.socket_path, self._bridge.pid,
                 self.options.stiffness)
        return self

    def _wait_first_frame(self) -> L.Sensors:
        link = self._link
        assert link is not None and self._bridge is not None
        deadline = time.monotonic() + self.options.connect_timeout_s + 2.0
        while time.monotonic() < deadline:
            if self._bridge.poll() is not None:
                raise EndpointError(link.message or f"the LoLA bridge exited with code {self._bridge.returncode}")
            sensors = link.read_sensors()
            if sensors is not None and link.state == L.DRIVING:
                return sensors
            if link.state == L.GONE:
                raise EndpointError(link.message)
            if link.state in (L.RESTING, L.RESTED):
                raise EndpointError(f"LoLA at {self.socket_path}: {link.message}")
            time.sleep(0.005)
        raise EndpointError(f"no LoLA sensor map from {self.socket_path} within "
                            f"{self.options.connect_timeout_s + 2.0:g} s")

    def _start_control(self, sensors: L.Sensors) -> None:
        smap = SensorMap(sensors.values)
        hold = clamp_to_limits(smap.body("Position"))
        start = smap.body("Stiffness")
        steps = max(1, int(round(self.options.stiffness_ramp_s / _RAMP_STEP_S)))
        for i in range(1, steps + 1):
            self._stiffness_body = start + (self.options.stiffness - start) * i / steps
            self._write(hold)
            if i < steps:
                time.sleep(_RAMP_STEP_S)
                self._check_bridge()

    def __exit__(self, *exc: object) -> None:
        try:
            if self._bridge is not None and self._bridge.poll() is None and not self._rested:
                self._rest_and_wait()
        except EndpointError as exc_:
            log.error("LoLA: leaving: %s", exc_)
        finally:
            self._shut_bridge()

    def _shut_bridge(self) -> None:
        bridge, link = self._bridge, self._link
        self._bridge = None
        if link is not None:
            link.request(L.REQUEST_QUIT)
        if bridge is not None:
            try:
                bridge.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                log.error("the LoLA bridge did not quit; killing it (the robot keeps its last LoLA values)")
                bridge.kill()
                bridge.wait()
            self.bridge_exit_code = bridge.returncode
        if link is not None:
            counters = link.counters()
            log.info("LoLA bridge: %d frames answered, %d late, %d malformed maps", counters["frames"],
                     counters["late_answers"], counters["malformed"])
            self.bridge_counters = counters
            link.remove()
        self._link = None

    def _rest_and_wait(self, timeout_s: float = 10.0) -> None:
        link = self._link
        assert link is not None and self._bridge is not None
        link.request(L.REQUEST_REST)
        deadline = time.monotonic() + timeout_s
        while link.state != L.RESTED:
            if self._bridge.poll() is not None or link.state == L.GONE:
                raise EndpointError(f"the LoLA bridge is gone before the robot was rested: {link.message}")
            if time.monotonic() > deadline:
                raise EndpointError(f"the LoLA bridge did not rest the robot within {timeout_s:g} s")
            time.sleep(0.01)
        self._rested = True

    def rest(self) -> None:
        """The safe posture under LoLA: the bridge ramps to the crouch, then stiffness off."""
        if self._bridge is None:
            raise EndpointError("LolaEndpoint used outside its 'with' block")
        self._rest_and_wait()
        log.info("LoLA: crouched, stiffness off (safe posture, by the bridge)")

    # -- per tick -----------------------------------------------------------------------
    def _check_bridge(self) -> L.LolaLink:
        link, bridge = self._link, self._bridge
        if link is None or bridge is None:
            raise EndpointError("LolaEndpoint used outside its 'with' block")
        state = link.state
        if state == L.DRIVING:
            if bridge.poll() is not None:
                raise EndpointError(f"the LoLA bridge process exited (code {bridge.returncode}); "
                                    f"the robot keeps its last LoLA values")
            return link
        if state == L.GONE:
            raise EndpointError(f"lost LoLA at {self.socket_path}: {link.message}")
        if link.cause == L.CAUSE_STALLED:
            raise EndpointStalled(f"the LoLA bridge rested the robot: {link.message}; this daemon stood still "
                                  f"and must not drive it again")
        raise EndpointError(f"LoLA at {self.socket_path}: {link.message} (the bridge rested the robot)")

    def read_sensors(self) -> SensorFrame:
        link = self._check_bridge()
        # None while the bridge is mid-write: the previous map, whose age is checked all the same.
        sensors = link.read_sensors() or self._last_sensors
        if sensors is None:
            raise EndpointError("no LoLA sensor map yet")
        self._last_sensors = sensors
        age_ms = (time.monotonic_ns() - sensors.t_ns) / 1e6
        if age_ms > self.options.stale_frame_ms:
            raise EndpointError(f"the newest LoLA sensor map is {age_ms:.0f} ms old "
                                f"(> {self.options.stale_frame_ms:g} ms): LoLA or its bridge stopped")
        smap = SensorMap(sensors.values)
        return SensorFrame(
            t_mono_ns=sensors.t_ns,
            accelerometer_mps2=smap["Accelerometer"].copy(),
            gyroscope_radps=smap["Gyroscope"].copy(),
            torso_angle_rad=smap["Angles"].copy(),
            joint_positions_rad=smap.body("Position"),
            fsr_kg=smap["FSR"].copy(),
        )

    def command_joints(self, targets_rad: np.ndarray) -> None:
        t = np.asarray(targets_rad, dtype=float)
        if t.shape != (_N,) or not np.all(np.isfinite(t)):
            raise EndpointError(f"joint targets must be finite with shape ({_N},), got {t.shape}")
        self._check_bridge()
        self._armed = True
        self._write(clamp_to_limits(t))

    def _write(self, q: np.ndarray) -> None:
        assert self._link is not None
        self._last_target = q
        self._link.write_targets(q, self._stiffness_body, armed=self._armed)

    # -- optional abilities -------------------------------------------------------------
    def set_joint_stiffness(self, stiffness: np.ndarray) -> None:
        """(26,) stiffnesses 0..1, sent with the next target (and now, with the last one)."""
        k = np.asarray(stiffness, dtype=float)
        if k.shape != (_N,) or not np.all((k >= 0.0) & (k <= 1.0)):
            raise EndpointError(f"stiffness must be ({_N},) values in 0..1")
        self._stiffness_body = k.copy()
        if self._last_target is not None:
            self._write(self._last_target)

    def body_status(self) -> dict[str, Any]:
        """Battery, per-joint temperature/current/stiffness/status (body order) of the newest map
        (readable after a rest too, while the bridge still serves LoLA)."""
        link = self._link
        if link is None or link.state == L.GONE:
            self._check_bridge()
        sensors = link.read_sensors()
        if sensors is None:
            raise EndpointError("no LoLA sensor map yet")
        smap = SensorMap(sensors.values)
        battery = smap["Battery"]
        return {
            "battery_charge": float(battery[0]), "battery_current_a": float(battery[2]),
            "battery_temperature_c": float(battery[3]),
            "temperature_c": smap.body("Temperature"), "current_a": smap.body("Current"),
            "stiffness": smap.body("Stiffness"), "status": smap.body("Status"),
            "fall_manager": None,  # LoLA has none: the bridge owns the safe posture
            "bridge": link.counters(),
        }
