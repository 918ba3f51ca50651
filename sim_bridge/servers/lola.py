"""The simulated Nao served over LoLA's protocol: a Unix socket, msgpack maps, 83.33 Hz real time.

:class:`LolaSimServer` wraps :class:`sim_bridge.sim_endpoint.SimNaoEndpoint` (its control
period set to LoLA's 12 ms: three 250 Hz physics steps), listens on a Unix socket (default
``/tmp/robocup``, as a Nao V6) and, in its own thread, every 12 ms on its own clock:
sends one sensor map (``robot_side.endpoints.lola.messages``), takes the client's answer, applies it
(positions; stiffness scales each servo's force as in ``mrmc sim naoqi``) and steps the
physics. Every frame it serves and every answer it gets is recorded (``records``; saved as
``.npz`` with ``record_path``), which is how the tests measure what the robot was told.

What it does where a real LoLA's behaviour is documented, and where it is assumed (the
README's "Running on a real Nao" says the same):

* documented: a sensor map every 12 ms whatever the client does; the client answers each
  with an actuator map of ``Position`` / ``Stiffness`` (25 each, LoLA order) and LEDs; one
  client at a time on the socket; no fall manager: the robot does what the map says.
* assumed: a client that does not answer (stalled) leaves the robot holding the last
  values it sent; frames a client does not read are dropped rather than queued without
  bound; a map that does not check (a wrong key, a wrong length, a non-number) is ignored
  whole and counted (``wrong_maps``), the robot keeps the previous values; a client that
  closes the socket leaves the robot holding its last values, and the next client may
  connect.

A robot that lies, for tests of ``mrmc robot check``: ``sensor_overrides`` replaces sensor
values (``{"Battery": {0: 0.02}}``) and ``frozen_joints`` names joints whose motors ignore
their commands.
"""

from __future__ import annotations

import logging
import math
import os
import select
import socket
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.endpoints.lola.messages import (
    DEFAULT_SOCKET_PATH,
    FRAME_PERIOD_S,
    LOLA_JOINT_NAMES,
    LOLA_TO_BODY,
    N_LOLA_JOINTS,
    SENSOR_LENGTHS,
    LolaWireError,
    body_to_lola,
    check_actuator_map,
    encode_sensor_map,
    unpacker,
)
from robot_side.nao_model.body import (
    BODY_JOINT_NAMES,
    HIP_YAW_PITCH_MASTER,
    HIP_YAW_PITCH_SLAVE,
    JOINT_INDEX,
    clamp_to_limits,
)
from robot_side.common.stats import percentiles
from sim_bridge.servers.naoqi import (
    SIM_BATTERY_CHARGE,
    SIM_TEMPERATURE_C,
    apply_stiffness,
    motor_forces,
    wait_on_thread,
)

log = logging.getLogger(__name__)

# An answer still missing this long after its frame counts as missed (not only late).
MISSED_AFTER_S = 0.1
_N = len(BODY_JOINT_NAMES)
SIM_ROBOT_CONFIG = ("SIMULATED-BODY", "6.0.0", "SIMULATED-HEAD", "6.0.0")
# What the simulator has no model of, as a resting Nao V6 reports it.
SIM_BATTERY = (SIM_BATTERY_CHARGE, 0.0, -0.8, 30.0)  # charge, status, current (A), temperature
SIM_SONAR_M = (2.55, 2.55)


def body_from_lola(values: np.ndarray, previous_body: np.ndarray) -> np.ndarray:
    """(25,) LoLA-order values -> (26,) body order (RHipYawPitch follows LHipYawPitch)."""
    out = np.array(previous_body, dtype=float)
    out[LOLA_TO_BODY] = values
    out[JOINT_INDEX[HIP_YAW_PITCH_SLAVE]] = out[JOINT_INDEX[HIP_YAW_PITCH_MASTER]]
    return out


class LolaSimServer:
    """A SimNaoEndpoint behind LoLA's socket (see the module docstring); a context manager."""

    def __init__(self, *, socket_path: str = DEFAULT_SOCKET_PATH, sim_options: dict[str, Any] | None = None,
                 record_path: str | Path | None = None,
                 sensor_overrides: dict[str, dict[int, float]] | None = None,
                 frozen_joints: tuple[str, ...] = (), realtime: bool = False) -> None:
        self.socket_path = str(socket_path)
        self.sim_options = dict(sim_options or {})
        self.record_path = Path(record_path) if record_path is not None else None
        self.sensor_overrides = {k: dict(v) for k, v in (sensor_overrides or {}).items()}
        for key, idx in self.sensor_overrides.items():
            if key not in SENSOR_LENGTHS or any(not 0 <= int(i) < SENSOR_LENGTHS[key] for i in idx):
                raise ValueError(f"sensor override {key}{sorted(idx)}: not a LoLA sensor value")
        unknown = [j for j in frozen_joints if j not in LOLA_JOINT_NAMES]
        if unknown:
            raise ValueError(f"frozen joints {unknown}: not LoLA joints")
        self.frozen_joints = tuple(frozen_joints)
        # A robot's LoLA runs at real-time priority; on a shared machine, so may its stand-in (if permitted).
        self.realtime = bool(realtime)
        self.endpoint: Any = None
        self._listener: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self.pacer: Any = None
        self.frames = 0
        self.answers = 0
        self.late_answers = 0
        self.missed_answers = 0
        self.dropped_frames = 0
        self.wrong_maps = 0
        self.wrong_map_reasons: dict[str, int] = {}
        self.clients = 0
        self.clients_closed = 0
        self.connected = threading.Event()
        self.records: dict[str, list[Any]] = {"t_send_ns": [], "answer_ms": [], "position": [], "stiffness": [],
                                              "client": []}

    # -- lifetime -----------------------------------------------------------------------
    def __enter__(self) -> LolaSimServer:
        from robot_side.common.pacing import RatePacer
        from sim_bridge.sim_endpoint import SimNaoEndpoint

        self.endpoint = SimNaoEndpoint(period_s=FRAME_PERIOD_S, **self.sim_options).__enter__()
        try:
            ep = self.endpoint
            self._base_force = motor_forces(ep)
            # The robot stands stiff after spawning; its actuators start where the settling left them.
            self.position_body = np.asarray(ep.last_command_rad(), dtype=float).copy()
            self.stiffness_body = np.ones(_N)
            self._frozen_at = {j: float(self.position_body[JOINT_INDEX[j]]) for j in self.frozen_joints}
            path = Path(self.socket_path)
            if path.is_socket():
                path.unlink()  # a stale socket of an earlier run
            listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            listener.bind(self.socket_path)
            listener.listen(1)
            listener.setblocking(False)  # looked at once a frame; the 12 ms loop never waits for a client
            self._listener = listener
            self.pacer = RatePacer(1.0 / FRAME_PERIOD_S)
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="lola-sim", daemon=True)
            self._thread.start()
        except BaseException:
            self._shutdown()
            raise
        log.info("simulated Nao served as LoLA on %s (83.33 Hz)", self.socket_path)
        return self

    def __exit__(self, *exc: object) -> None:
        self._shutdown()

    def _shutdown(self) -> None:
        self._stop.set()
        try:
            if self._thread is not None:
                self._thread.join(timeout=5.0)
        finally:
            self._thread = None
            if self._listener is not None:
                self._listener.close()
                self._listener = None
                try:
                    os.unlink(self.socket_path)
                except FileNotFoundError:
                    pass
            if self.endpoint is not None:
                self.endpoint.__exit__(None, None, None)
                self.endpoint = None
            if self.record_path is not None:
                self.save(self.record_path)

    def save(self, path: str | Path) -> None:
        r = self.records
        np.savez(path, t_send_ns=np.asarray(r["t_send_ns"], dtype=np.int64),
                 answer_ms=np.asarray(r["answer_ms"], dtype=float),
                 position=np.asarray(r["position"], dtype=float).reshape(-1, N_LOLA_JOINTS),
                 stiffness=np.asarray(r["stiffness"], dtype=float).reshape(-1, N_LOLA_JOINTS),
                 client=np.asarray(r["client"], dtype=np.int64), joint_names=np.array(LOLA_JOINT_NAMES))

    # -- the 12 ms loop -----------------------------------------------------------------
    def _run(self) -> None:
        client: socket.socket | None = None
        reader = unpacker()
        pending: deque[tuple[int, int]] = deque()  # (frame index, send time) awaiting an answer
        if self.realtime:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(20))
            except (AttributeError, PermissionError, OSError) as exc:
                log.warning("LoLA simulation: no real-time priority (%s)", exc)
        try:
            self.pacer.wait_next()
            while not self._stop.is_set():
                if client is None:
                    client = self._accept()
                    reader, pending = unpacker(), deque()
                t_send = time.monotonic_ns()
                index = len(self.records["t_send_ns"])
                if client is not None:
                    sent = self._send_frame(client)
                    if sent is None:
                        client = self._client_left(client, pending)
                    else:
                        if sent:
                            pending.append((index, t_send))
                        client = self._collect(client, reader, pending,
                                               deadline_ns=t_send + int(FRAME_PERIOD_S * 1e9))
                self._record(index, t_send)
                self._step()
                self.pacer.wait_next()
        except BaseException as exc:
            self._error = exc
            log.exception("the LoLA simulation thread stopped")
        finally:
            if client is not None:
                client.close()

    def _accept(self) -> socket.socket | None:
        assert self._listener is not None
        try:
            conn, _ = self._listener.accept()
        except (TimeoutError, BlockingIOError):
            return None
        conn.setblocking(False)
        self.clients += 1
        self.connected.set()
        log.info("LoLA client %d connected", self.clients)
        return conn

    def sensor_values(self) -> dict[str, Any]:
        """The sensor map this frame: the simulator's sensors in LoLA's keys, order and units."""
        frame = self.endpoint.read_sensors()
        values: dict[str, Any] = {
            "Position": body_to_lola(frame.joint_positions_rad), "Stiffness": body_to_lola(self.stiffness_body),
            "Temperature": [SIM_TEMPERATURE_C] * N_LOLA_JOINTS, "Current": [0.0] * N_LOLA_JOINTS,
            "Status": [0] * N_LOLA_JOINTS, "Battery": list(SIM_BATTERY),
            "Accelerometer": list(frame.accelerometer_mps2), "Gyroscope": list(frame.gyroscope_radps),
            "Angles": list(frame.torso_angle_rad), "FSR": list(frame.fsr_kg), "Touch": [0.0] * 14,
            "Sonar": list(SIM_SONAR_M), "RobotConfig": list(SIM_ROBOT_CONFIG),
        }
        for key, idx in self.sensor_overrides.items():
            values[key] = [float(v) for v in values[key]]
            for i, v in idx.items():
                values[key][int(i)] = float(v)
        return values

    def _client_left(self, client: socket.socket, pending: deque) -> None:
        self.clients_closed += 1
        log.info("LoLA client %d closed the socket; the robot holds its last values", self.clients)
        client.close()
        self.missed_answers += len(pending)
        pending.clear()

    def _send_frame(self, client: socket.socket) -> bool | None:
        """Send this frame's map: True sent, False dropped (the client does not read), None the client left."""
        data = encode_sensor_map(self.sensor_values())
        self.frames += 1
        try:
            sent = client.send(data)
        except BlockingIOError:
            sent = 0
        except OSError:
            return None
        if sent != len(data):
            # The client does not read: the frame is dropped (a partial one would corrupt the stream,
            # so a client that reads again gets whole maps only once the buffer drained).
            self.dropped_frames += 1
            if sent:
                self._rest_of_frame = data[sent:]
                self._flush_rest(client)
            return False
        return True

    def _flush_rest(self, client: socket.socket) -> None:
        # Finish a partly sent map before anything else (blocking briefly is better than a torn map).
        rest = getattr(self, "_rest_of_frame", b"")
        client.setblocking(True)
        client.settimeout(FRAME_PERIOD_S)
        try:
            client.sendall(rest)
        except OSError:
            pass
        finally:
            client.setblocking(False)
            self._rest_of_frame = b""

    def _collect(self, client: socket.socket, reader: Any, pending: deque, *, deadline_ns: int) -> socket.socket | None:
        """Read answers until this frame's is in (or its deadline); apply each; None if the client left."""
        while True:
            waiting_for_this = bool(pending) and pending[-1][1] >= deadline_ns - int(FRAME_PERIOD_S * 1e9)
            # Not waiting: still look (without blocking) for answers and for a closed socket.
            remaining = max(0.0, (deadline_ns - time.monotonic_ns()) / 1e9) if waiting_for_this else 0.0
            ready, _, _ = select.select([client], [], [], remaining)
            if not ready:
                break
            try:
                data = client.recv(65536)
            except BlockingIOError:
                continue
            except OSError:
                data = b""
            if not data:
                return self._client_left(client, pending)
            try:
                reader.feed(data)
                messages = list(reader)
            except Exception as exc:  # noqa: BLE001 - a broken stream is a wrong map, counted
                messages = [LolaWireError(f"not msgpack: {type(exc).__name__}")]
            for message in messages:
                self._take_answer(message, pending)
        now = time.monotonic_ns()
        while pending and now - pending[0][1] > MISSED_AFTER_S * 1e9:
            pending.popleft()
            self.missed_answers += 1
        return client

    def _take_answer(self, message: Any, pending: deque) -> None:
        if pending:
            index, t_send = pending.popleft()
            ms = (time.monotonic_ns() - t_send) / 1e6
            self.answers += 1
            if ms > FRAME_PERIOD_S * 1e3:
                self.late_answers += 1
            if index < len(self.records["answer_ms"]):
                self.records["answer_ms"][index] = ms
            else:
                self._answer_ms_now = ms
        try:
            if isinstance(message, LolaWireError):
                raise message
            actuators = check_actuator_map(message)
        except LolaWireError as exc:
            self.wrong_maps += 1
            reason = str(exc).split(":")[0]
            self.wrong_map_reasons[reason] = self.wrong_map_reasons.get(reason, 0) + 1
            return
        if "Position" in actuators:
            self.position_body = clamp_to_limits(body_from_lola(actuators["Position"], self.position_body))
        if "Stiffness" in actuators:
            self.stiffness_body = np.clip(body_from_lola(actuators["Stiffness"], self.stiffness_body), 0.0, 1.0)

    def _record(self, index: int, t_send: int) -> None:
        r = self.records
        r["t_send_ns"].append(t_send)
        r["answer_ms"].append(getattr(self, "_answer_ms_now", math.nan))
        self._answer_ms_now = math.nan
        r["position"].append(body_to_lola(self.position_body))
        r["stiffness"].append(body_to_lola(self.stiffness_body))
        r["client"].append(self.clients)

    def _step(self) -> None:
        ep = self.endpoint
        command = self.position_body.copy()
        for name, value in self._frozen_at.items():
            command[JOINT_INDEX[name]] = value
        apply_stiffness(ep, self._base_force, self.stiffness_body)
        ep.command_joints(clamp_to_limits(command))
        ep.step_tick()

    # -- running ------------------------------------------------------------------------
    def wait(self, seconds: float | None = None, stop_event: threading.Event | None = None) -> None:
        """Block until ``seconds`` passed, ``stop_event`` is set or the simulation thread died."""
        wait_on_thread(self._thread, lambda: self._error, seconds=seconds, stop_event=stop_event,
                       what="the LoLA simulation thread")

    def summary(self) -> dict[str, Any]:
        answered = np.asarray(self.records["answer_ms"], dtype=float)
        out: dict[str, Any] = {
            "socket": self.socket_path, "frames": self.frames, "answers": self.answers,
            "late_answers": self.late_answers, "missed_answers": self.missed_answers,
            "dropped_frames": self.dropped_frames, "wrong_maps": self.wrong_maps,
            "wrong_map_reasons": dict(self.wrong_map_reasons), "clients": self.clients,
            "clients_closed": self.clients_closed,
            "answer_ms": percentiles(answered[np.isfinite(answered)]),
        }
        if self.pacer is not None:
            out.update(late_frames=self.pacer.late, overruns=self.pacer.overruns)
        if self.endpoint is not None:
            truth = self.endpoint.ground_truth()
            out.update(fallen=bool(truth.fallen), distance_walked_m=float(truth.distance_walked_m))
        return out
