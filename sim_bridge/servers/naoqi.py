"""The simulated Nao served as NAOqi services (ALMemory, ALMotion, DCM) over real libqi.

:class:`NaoqiSimServer` wraps :class:`sim_bridge.sim_endpoint.SimNaoEndpoint`, steps it in real
time at 50 Hz in its own thread (``robot_side.common.pacing.RatePacer``) and answers, on
``tcp://HOST:PORT``, the calls a real Nao's NAOqi answers at that level, with the same keys,
shapes and units:

* ``ALMemory.getData(key)`` / ``getListData([keys])`` / ``insertData`` / ``getDataListName``:
  ``Device/SubDeviceList/InertialSensor/{AccelerometerX..Z, GyroscopeX..Z, AngleX..Z}/Sensor/Value``
  (m/s^2, rad/s, rad), ``Device/SubDeviceList/<Joint>/Position/Sensor/Value`` and
  ``.../Position/Actuator/Value`` (rad), ``.../Hardness/Actuator/Value`` (0..1),
  ``Device/SubDeviceList/{L,R}Foot/FSR/{FrontLeft,..,RearRight,TotalWeight}/Sensor/Value`` (kg),
  ``DCM/Time`` (ms), and, with no model behind them, ``.../<Joint>/Temperature/Sensor/Value``
  (35 degC) and ``Device/SubDeviceList/Battery/Charge/Sensor/Value`` (0.9). An unknown key raises, as NAOqi does.
* ``ALMotion.setAngles(names, angles, fractionMaxSpeed)`` (non-blocking; each joint moves
  towards its goal at most at ``fractionMaxSpeed`` times its maximum speed, as ALMotion's
  interpolation does), ``changeAngles``, ``getAngles(names, useSensors)`` (a list of floats),
  ``setStiffnesses`` / ``getStiffnesses``, ``getBodyNames(name)`` (NAOqi's Body order and
  chains), ``wakeUp`` / ``rest`` / ``robotIsWakeUp``, ``setFallManagerEnabled``.
* ``DCM.getTime(offset_ms)``, ``createAlias([name, [keys]])``, ``setAlias`` with
  "time-mixed" or "time-separate" commands and "ClearAll" / "ClearAfter" / "ClearBefore" /
  "Merge", ``set([key, update, [[value, time_ms], ...]])``: timed commands on
  ``Position/Actuator/Value`` and ``Hardness/Actuator/Value`` keys, interpolated linearly
  from the actuator's value when the command arrived to each command's time, as the DCM does.

Stiffness acts on the simulated servos: a joint's motor force is scaled by its stiffness,
and a limp joint (stiffness 0) keeps 15 % of it, holding its last actuator value: a stand-in
for a Nao's gear friction, enough to keep a crouched robot crouched but not a standing one
(released standing, it sinks and falls within ~1.5 s). ``rest()`` moves the legs under the
hips, crouches (all joints in step) and then removes stiffness, so a robot left by a client
stays crouched rather than lying on the floor.
This is the only place that reaches into ``SimNaoEndpoint``'s private ``_max_force``.

One more service, ``MrmcSimTruth`` (not NAOqi; a real robot has none), answers
``groundTruth()`` for tests and for ``mrmc sim naoqi --json``, counts calls
(``callCounts``, ``firstCallTimes``) and injects sensor faults
(``injectSensorFault(key, "nan"|"none", seconds)``: ``getListData`` serves NaN or None for it).
"""

from __future__ import annotations

import bisect
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robot_side.endpoints.protocol import (
    ACCELEROMETER_KEYS,
    BATTERY_CHARGE_KEY,
    FSR_KEYS,
    GYROSCOPE_KEYS,
    JOINT_POSITION_KEYS,
    JOINT_TEMPERATURE_KEYS,
    TORSO_ANGLE_KEYS,
)
from robot_side.link.exposure import local_host
from robot_side.nao_model.body import (
    BODY_JOINT_NAMES,
    HIP_YAW_PITCH_MASTER,
    HIP_YAW_PITCH_SLAVE,
    JOINT_INDEX,
    MAX_VELOCITY_RADPS,
    clamp_to_limits,
)

log = logging.getLogger(__name__)

DEFAULT_PORT = 9559
RATE_HZ = 50.0
ANGLE_Z_KEY = "Device/SubDeviceList/InertialSensor/AngleZ/Sensor/Value"
DCM_TIME_KEY = "DCM/Time"
POSITION_ACTUATOR_KEYS = tuple(f"Device/SubDeviceList/{n}/Position/Actuator/Value" for n in BODY_JOINT_NAMES)
HARDNESS_ACTUATOR_KEYS = tuple(f"Device/SubDeviceList/{n}/Hardness/Actuator/Value" for n in BODY_JOINT_NAMES)
TOTAL_WEIGHT_KEYS = tuple(f"Device/SubDeviceList/{f}/FSR/TotalWeight/Sensor/Value" for f in ("LFoot", "RFoot"))

# ALMotion.getBodyNames chains (NAOqi's names for a Nao H25 with hands).
CHAINS: dict[str, tuple[str, ...]] = {
    "Head": BODY_JOINT_NAMES[0:2],
    "LArm": BODY_JOINT_NAMES[2:8],
    "LLeg": BODY_JOINT_NAMES[8:14],
    "RLeg": BODY_JOINT_NAMES[14:20],
    "RArm": BODY_JOINT_NAMES[20:26],
}
CHAINS["Body"] = BODY_JOINT_NAMES
CHAINS["JointActuators"] = BODY_JOINT_NAMES
CHAINS["Joints"] = BODY_JOINT_NAMES
CHAINS["Arms"] = CHAINS["LArm"] + CHAINS["RArm"]
CHAINS["Legs"] = CHAINS["LLeg"] + CHAINS["RLeg"]

# What the simulator has no model of, as a resting robot reports it (both servers serve these).
SIM_TEMPERATURE_C = 35.0
SIM_BATTERY_CHARGE = 0.9
# Below this stiffness ALMotion.robotIsWakeUp() says no.
LIMP_STIFFNESS = 0.05
# A limp simulated servo keeps this fraction of its force (gear friction's stand-in).
MIN_FORCE_FRACTION = 0.15
# rest(): first the legs of a standing crouch (feet together, no roll), then the crouch it
# leaves the robot in before it removes stiffness.
_STAND_POSTURE = {"LHipYawPitch": 0.0, "LHipRoll": 0.0, "LHipPitch": -0.45, "LKneePitch": 0.9, "LAnklePitch": -0.45,
                  "LAnkleRoll": 0.0, "RHipRoll": 0.0, "RHipPitch": -0.45, "RKneePitch": 0.9, "RAnklePitch": -0.45,
                  "RAnkleRoll": 0.0}
_REST_POSTURE = {"LHipPitch": -1.0, "LKneePitch": 2.0, "LAnklePitch": -1.1,
                 "RHipPitch": -1.0, "RKneePitch": 2.0, "RAnklePitch": -1.1,
                 "LShoulderPitch": 1.4, "RShoulderPitch": 1.4, "LElbowRoll": -0.4, "RElbowRoll": 0.4}


def _require_qi() -> Any:
    from robot_side.endpoints.naoqi.endpoint import import_qi

    return import_qi()


def dcm_time_ms() -> int:
    """The DCM clock: integer milliseconds on this machine's monotonic clock (int32 range)."""
    return int(time.monotonic_ns() // 1_000_000) % (1 << 31)


def resolve_names(names: Any) -> tuple[str, ...]:
    """NAOqi's ``names`` argument: a joint, a chain ("Body", "LLeg", ...) or a list of either."""
    if isinstance(names, str):
        if names in CHAINS:
            return CHAINS[names]
        if names in JOINT_INDEX:
            return (names,)
        raise RuntimeError(f"ALMotion: unknown joint or chain name {names!r}")
    out: list[str] = []
    for n in names:
        out.extend(resolve_names(str(n)))
    return tuple(out)


def _per_name(values: Any, count: int, what: str) -> np.ndarray:
    # NAOqi accepts one value for all names or one value per name.
    if isinstance(values, (int, float)):
        return np.full(count, float(values))
    arr = np.asarray([float(v) for v in values], dtype=float)
    if arr.shape == (1,):
        return np.full(count, arr[0])
    if arr.shape != (count,):
        raise RuntimeError(f"ALMotion: {what} has {arr.size} values for {count} joints")
    return arr


@dataclass
class _Timeline:
    """One DCM actuator's timed commands: interpolated from (anchor time, value) to each command."""

    anchor_t_ms: float
    anchor_value: float
    points: list[tuple[float, float]] = field(default_factory=list)

    def value_at(self, now_ms: float) -> float:
        while self.points and self.points[0][0] <= now_ms:
            self.anchor_t_ms, self.anchor_value = self.points.pop(0)
        if not self.points:
            return self.anchor_value
        t1, v1 = self.points[0]
        span = t1 - self.anchor_t_ms
        if span <= 0:
            return v1
        a = (now_ms - self.anchor_t_ms) / span
        return self.anchor_value + (v1 - self.anchor_value) * min(1.0, max(0.0, a))

    @property
    def done(self) -> bool:
        return not self.points

    def update(self, kind: str, commands: list[tuple[float, float]], now_ms: float, current: float) -> None:
        commands = sorted(commands)
        if kind == "ClearAll":
            self.points = []
        elif kind == "ClearAfter" and commands:
            self.points = [pt for pt in self.points if pt[0] < commands[0][0]]
        elif kind == "ClearBefore" and commands:
            self.points = [pt for pt in self.points if pt[0] > commands[-1][0]]
        elif kind != "Merge":
            raise RuntimeError(f"DCM: unknown update type {kind!r} (ClearAll, ClearAfter, ClearBefore, Merge)")
        if not self.points:
            # Interpolation starts from where the actuator is now.
            self.anchor_t_ms, self.anchor_value = now_ms, current
        for pt in commands:
            bisect.insort(self.points, pt)


class SimNaoqiState:
    """What the services share with the stepping thread. Service calls take ``lock`` briefly;
    the physics step runs outside it, and reads come from the ``memory`` snapshot swapped in
    once per tick."""

    def __init__(self, actuator_rad: np.ndarray) -> None:
        self.lock = threading.Lock()
        n = len(BODY_JOINT_NAMES)
        self.actuator_rad = np.asarray(actuator_rad, dtype=float).copy()
        self.goal_rad = self.actuator_rad.copy()
        self.speed_fraction = np.ones(n)
        self.stiffness = np.zeros(n)
        self.position_timelines: dict[int, _Timeline] = {}
        self.hardness_timelines: dict[int, _Timeline] = {}
        self.aliases: dict[str, tuple[str, ...]] = {}
        self.extra_memory: dict[str, Any] = {}
        self.fall_manager_enabled = True
        self.calls: dict[str, int] = {}
        self.first_call_ns: dict[str, int] = {}
        # Injected sensor faults: key -> (value served instead, until this monotonic ns).
        self.sensor_faults: dict[str, tuple[Any, int]] = {}
        # Key -> value; replaced whole each tick (readers never see half a tick).
        self.memory: dict[str, Any] = {}
        self.truth: dict[str, Any] = {}

    def count(self, name: str) -> None:
        # Services are called from several libqi threads at once.
        with self.lock:
            self.calls[name] = self.calls.get(name, 0) + 1
            # CLOCK_MONOTONIC is system-wide: tests compare it with their own signal times.
            self.first_call_ns.setdefault(name, time.monotonic_ns())

    # -- per tick ------------------------------------------------------------------------
    def next_targets(self, now_ms: float, period_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance the actuator values one tick; return (position command, stiffness)."""
        with self.lock:
            for j, tl in list(self.hardness_timelines.items()):
                self.stiffness[j] = min(1.0, max(0.0, tl.value_at(now_ms)))
                if tl.done:
                    del self.hardness_timelines[j]
            # ALMotion's interpolation: towards the goal at fraction x max speed.
            step = self.speed_fraction * MAX_VELOCITY_RADPS * period_s
            moved = self.actuator_rad + np.clip(self.goal_rad - self.actuator_rad, -step, step)
            for j, tl in list(self.position_timelines.items()):
                moved[j] = tl.value_at(now_ms)
                self.goal_rad[j] = moved[j]
                if tl.done:
                    del self.position_timelines[j]
            self.actuator_rad = clamp_to_limits(moved)
            self.stiffness[JOINT_INDEX[HIP_YAW_PITCH_SLAVE]] = self.stiffness[JOINT_INDEX[HIP_YAW_PITCH_MASTER]]
            return self.actuator_rad.copy(), self.stiffness.copy()

    # -- ALMotion ------------------------------------------------------------------------
    def set_goals(self, names: tuple[str, ...], angles: np.ndarray, fraction: float, *, relative: bool) -> None:
        if not 0.0 < fraction <= 1.0:
            raise RuntimeError(f"ALMotion: fractionMaxSpeed {fraction} must be in (0, 1]")
        idx = [JOINT_INDEX[n] for n in names]
        with self.lock:
            goal = self.goal_rad.copy()
            for j, a in zip(idx, angles):
                goal[j] = (goal[j] + a) if relative else a
                self.speed_fraction[j] = fraction
                self.position_timelines.pop(j, None)
            if JOINT_INDEX[HIP_YAW_PITCH_SLAVE] in idx and JOINT_INDEX[HIP_YAW_PITCH_MASTER] not in idx:
                # Only the right one named: it moves the shared motor.
                goal[JOINT_INDEX[HIP_YAW_PITCH_MASTER]] = goal[JOINT_INDEX[HIP_YAW_PITCH_SLAVE]]
            self.goal_rad = clamp_to_limits(goal)

    def set_stiffness(self, names: tuple[str, ...], values: np.ndarray) -> None:
        with self.lock:
            for n, v in zip(names, values):
                j = JOINT_INDEX[n]
                self.stiffness[j] = min(1.0, max(0.0, float(v)))
                self.hardness_timelines.pop(j, None)

    # -- DCM -----------------------------------------------------------------------------
    def dcm_command(self, key: str, kind: str, commands: list[tuple[float, float]], now_ms: float) -> None:
        if key in self.aliases:
            for k in self.aliases[key]:
                self.dcm_command(k, kind, commands, now_ms)
            return
        parts = key.split("/")
        if len(parts) != 6 or parts[:2] != ["Device", "SubDeviceList"] or parts[2] not in JOINT_INDEX \
                or parts[4:] != ["Actuator", "Value"] or parts[3] not in ("Position", "Hardness"):
            raise RuntimeError(f"DCM: {key!r} is not an actuator key this robot has")
        j = JOINT_INDEX[parts[2]]
        hardness = parts[3] == "Hardness"
        with self.lock:
            table = self.hardness_timelines if hardness else self.position_timelines
            current = float(self.stiffness[j] if hardness else self.actuator_rad[j])
            tl = table.get(j)
            if tl is None:
                tl = table[j] = _Timeline(now_ms, current)
            tl.update(kind, commands, now_ms, current)


def motor_forces(endpoint: Any) -> np.ndarray | None:
    """The simulated servos' full motor forces, before any stiffness scales them."""
    return np.array(endpoint._max_force, dtype=float) if hasattr(endpoint, "_max_force") else None


def apply_stiffness(endpoint: Any, base_force: np.ndarray | None, stiffness: np.ndarray) -> None:
    """Scale each simulated servo's force by its joint's (26,) stiffness (a limp one keeps
    ``MIN_FORCE_FRACTION``); the LoLA server shares it."""
    if base_force is None:
        return
    scale = np.maximum(np.asarray(stiffness, dtype=float)[endpoint._body_of_pb], MIN_FORCE_FRACTION)
    endpoint._max_force = base_force * scale


def _snapshot(frame: Any, state: SimNaoqiState, truth: Any, now_ms: int) -> dict[str, Any]:
    mem: dict[str, Any] = {}
    fsr = np.asarray(frame.fsr_kg, dtype=float)
    for keys, values in (
        (ACCELEROMETER_KEYS, frame.accelerometer_mps2), (GYROSCOPE_KEYS, frame.gyroscope_radps),
        (TORSO_ANGLE_KEYS, frame.torso_angle_rad), (JOINT_POSITION_KEYS, frame.joint_positions_rad),
        (POSITION_ACTUATOR_KEYS, state.actuator_rad), (HARDNESS_ACTUATOR_KEYS, state.stiffness),
        (FSR_KEYS, fsr), (TOTAL_WEIGHT_KEYS, (fsr[:4].sum(), fsr[4:].sum())),
    ):
        mem.update(zip(keys, map(float, values)))
    mem.update(dict.fromkeys(JOINT_TEMPERATURE_KEYS, SIM_TEMPERATURE_C))
    mem[BATTERY_CHARGE_KEY] = SIM_BATTERY_CHARGE
    mem[ANGLE_Z_KEY] = float(truth.base_rpy_rad[2])
    mem[DCM_TIME_KEY] = now_ms
    return mem


def _memory_value(state: SimNaoqiState, key: str) -> Any:
    # A module function, not a method: libqi would publish any method not named "__*".
    value = state.memory.get(key)
    if value is None:
        value = state.extra_memory.get(key)
        if value is None:
            raise RuntimeError(f"ALMemory::getData: data {key!r} not found")
    return value


class ALMemoryService:
    """NAOqi's ALMemory, as far as sensors go (read from the tick's snapshot)."""

    def __init__(self, state: SimNaoqiState) -> None:
        self.__state = state

    def getData(self, key):
        return _memory_value(self.__state, str(key))

    def getListData(self, keys):
        self.__state.count("ALMemory.getListData")
        state = self.__state
        values = [_memory_value(state, str(k)) for k in keys]
        if state.sensor_faults:
            now = time.monotonic_ns()
            for i, k in enumerate(keys):
                fault = state.sensor_faults.get(str(k))
                if fault is not None and now < fault[1]:
                    values[i] = fault[0]
        return values

    def insertData(self, key, value):
        with self.__state.lock:
            self.__state.extra_memory[str(key)] = value

    def getDataListName(self):
        return sorted(set(self.__state.memory) | set(self.__state.extra_memory))


class ALMotionService:
    """NAOqi's ALMotion: joint control by angles and stiffness."""

    def __init__(self, state: SimNaoqiState) -> None:
        self.__state = state

    def setAngles(self, names, angles, fractionMaxSpeed):
        self.__state.count("ALMotion.setAngles")
        joints = resolve_names(names)
        self.__state.set_goals(joints, _per_name(angles, len(joints), "angles"), float(fractionMaxSpeed), relative=False)

    def changeAngles(self, names, changes, fractionMaxSpeed):
        joints = resolve_names(names)
        self.__state.set_goals(joints, _per_name(changes, len(joints), "changes"), float(fractionMaxSpeed), relative=True)

    def getAngles(self, names, useSensors):
        joints = resolve_names(names)
        mem = self.__state.memory
        kind = "Sensor" if useSensors else "Actuator"
        return [float(mem[f"Device/SubDeviceList/{n}/Position/{kind}/Value"]) for n in joints]

    def setStiffnesses(self, names, stiffnesses):
        self.__state.count("ALMotion.setStiffnesses")
        joints = resolve_names(names)
        self.__state.set_stiffness(joints, _per_name(stiffnesses, len(joints), "stiffnesses"))

    def getStiffnesses(self, names):
        joints = resolve_names(names)
        with self.__state.lock:
            return [float(self.__state.stiffness[JOINT_INDEX[n]]) for n in joints]

    def getBodyNames(self, name):
        return list(resolve_names(str(name)))

    def getJointNames(self, name):
        return list(resolve_names(str(name)))

    def wakeUp(self):
        self.__state.set_stiffness(BODY_JOINT_NAMES, np.ones(len(BODY_JOINT_NAMES)))

    def rest(self):
        # What a Nao's rest() looks like from outside: both feet under the hips, then a slow
        # crouch, then limp. All joints move in step (linear in time), as ALMotion's
        # interpolation does; joints racing at their own speeds would tip the robot over.
        state = self.__state
        state.count("ALMotion.rest")
        q = np.array(self.getAngles("Body", False), dtype=float)
        for posture, duration_s in ((_STAND_POSTURE, 0.4), (_REST_POSTURE, 0.8)):
            goal = q.copy()
            for name, value in posture.items():
                goal[JOINT_INDEX[name]] = value
            steps = int(round(duration_s / 0.02))
            for k in range(1, steps + 1):
                state.set_goals(BODY_JOINT_NAMES, q + (goal - q) * k / steps, 1.0, relative=False)
                time.sleep(0.02)
            q = goal
        time.sleep(0.2)
        state.set_stiffness(BODY_JOINT_NAMES, np.zeros(len(BODY_JOINT_NAMES)))

    def robotIsWakeUp(self):
        with self.__state.lock:
            return bool(np.all(self.__state.stiffness > LIMP_STIFFNESS))

    def setFallManagerEnabled(self, enable):
        with self.__state.lock:
            self.__state.fall_manager_enabled = bool(enable)

    def getFallManagerEnabled(self):
        return bool(self.__state.fall_manager_enabled)


class DCMService:
    """NAOqi's DCM: timed actuator commands (positions and hardness) on its millisecond clock."""

    def __init__(self, state: SimNaoqiState) -> None:
        self.__state = state

    def getTime(self, offset):
        return dcm_time_ms() + int(offset)

    def createAlias(self, params):
        name, keys = str(params[0]), tuple(str(k) for k in params[1])
        with self.__state.lock:
            self.__state.aliases[name] = keys
        return [name, list(keys)]

    def set(self, params):
        key, kind = str(params[0]), str(params[1])
        commands = [(float(c[1]), float(c[0])) for c in params[2]]
        self.__state.dcm_command(key, kind, commands, float(dcm_time_ms()))

    def setAlias(self, params):
        self.__state.count("DCM.setAlias")
        name, kind, layout = str(params[0]), str(params[1]), str(params[2])
        keys = self.__state.aliases.get(name)
        if keys is None:
            raise RuntimeError(f"DCM::setAlias: no alias {name!r} (createAlias first)")
        now = float(dcm_time_ms())
        if layout == "time-mixed":
            per_key = params[3]
            if len(per_key) != len(keys):
                raise RuntimeError(f"DCM::setAlias: {len(per_key)} command lists for {len(keys)} keys of {name!r}")
            for key, cmds in zip(keys, per_key):
                self.__state.dcm_command(key, kind, [(float(c[1]), float(c[0])) for c in cmds], now)
        elif layout == "time-separate":
            times = [float(t) for t in params[4]]
            values = params[5]
            if len(values) != len(keys):
                raise RuntimeError(f"DCM::setAlias: {len(values)} value lists for {len(keys)} keys of {name!r}")
            for key, vs in zip(keys, values):
                if len(vs) != len(times):
                    raise RuntimeError(f"DCM::setAlias: {key}: {len(vs)} values for {len(times)} times")
                self.__state.dcm_command(key, kind, [(t, float(v)) for t, v in zip(times, vs)], now)
        else:
            raise RuntimeError(f"DCM::setAlias: layout {layout!r} is not time-mixed or time-separate")


class SimTruthService:
    """Not NAOqi: the simulator's ground truth and counters, for tests and summaries."""

    def __init__(self, state: SimNaoqiState) -> None:
        self.__state = state

    def groundTruth(self):
        return dict(self.__state.truth)

    def callCounts(self):
        with self.__state.lock:
            return dict(self.__state.calls)

    def injectSensorFault(self, key, kind, seconds):
        # A failing sensor, as ALMemory.getListData shows it: "nan" serves NaN, "none" serves
        # None (no value) for `key` during the next `seconds`.
        if str(kind) not in ("nan", "none"):
            raise RuntimeError(f"injectSensorFault: kind {kind!r} is not 'nan' or 'none'")
        value = float("nan") if str(kind) == "nan" else None
        with self.__state.lock:
            self.__state.sensor_faults[str(key)] = (value, time.monotonic_ns() + int(float(seconds) * 1e9))

    def firstCallTimes(self):
        # Each counted call's first arrival, monotonic ns (a string: libqi's int is 32-bit here).
        with self.__state.lock:
            return {k: str(v) for k, v in self.__state.first_call_ns.items()}


class NaoqiSimServer:
    """A SimNaoEndpoint served as NAOqi services on ``tcp://host:port``, stepped in real time.

    Use as a context manager; ``port=0`` picks a free port (read ``.port`` / ``.url`` once
    entered); ``naoqi_url`` is what ``--endpoint`` takes. Long-running callers use :meth:`wait`.
    """

    def __init__(self, *, port: int = DEFAULT_PORT, host: str = "127.0.0.1", sim_options: dict[str, Any] | None = None,
                 rate_hz: float = RATE_HZ) -> None:
        if not 0 <= int(port) < 65536:
            raise ValueError(f"port {port}: must be in 0..65535 (0: any free port)")
        self.port = int(port)
        self.host = host
        self.sim_options = dict(sim_options or {})
        self.rate_hz = float(rate_hz)
        self.state: SimNaoqiState | None = None
        self.endpoint: Any = None
        self._session: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self.pacer: Any = None
        self.ticks = 0

    @property
    def url(self) -> str:
        return f"tcp://{self.host}:{self.port}"

    @property
    def naoqi_url(self) -> str:
        """What ``mrmc robot --endpoint`` takes on this machine (a wildcard bind is reached on loopback)."""
        return f"naoqi://{local_host(self.host)}:{self.port}"

    def __enter__(self) -> NaoqiSimServer:
        qi = _require_qi()
        from robot_side.common.pacing import RatePacer
        from sim_bridge.sim_endpoint import SimNaoEndpoint

        self.endpoint = SimNaoEndpoint(**self.sim_options).__enter__()
        try:
            ep = self.endpoint
            frame = ep.read_sensors()
            # The actuators start where the spawn's settling left them (not at the noisy sensors).
            self.state = SimNaoqiState(np.asarray(ep.last_command_rad()))
            # The simulated robot stands stiff after spawning, like a Nao after wakeUp().
            self.state.stiffness[:] = 1.0
            self._base_force = motor_forces(ep)
            self.state.memory = _snapshot(frame, self.state, ep.ground_truth(), dcm_time_ms())
            self._publish_truth()
            self.pacer = RatePacer(self.rate_hz)
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="naoqi-sim-step", daemon=True)
            self._thread.start()
            self._session = qi.Session()
            self._session.listenStandalone(self.url)
            if self.port == 0:
                # Port 0: the OS picked one; the session knows which.
                self.port = int(self._session.endpoints()[0].rsplit(":", 1)[1])
            self._services = {
                "ALMemory": ALMemoryService(self.state), "ALMotion": ALMotionService(self.state),
                "DCM": DCMService(self.state), "MrmcSimTruth": SimTruthService(self.state),
            }
            for name, obj in self._services.items():
                self._session.registerService(name, obj)
        except BaseException:
            self._shutdown()
            raise
        log.info("simulated Nao served as NAOqi (ALMemory, ALMotion, DCM) on %s", self.url)
        return self

    def __exit__(self, *exc: object) -> None:
        self._shutdown()

    def _shutdown(self) -> None:
        self._stop.set()
        try:
            if self._thread is not None:
                self._thread.join(timeout=5.0)
            if self._session is not None:
                self._session.close()
        finally:
            self._session = None
            self._thread = None
            if self.endpoint is not None:
                self.endpoint.__exit__(None, None, None)
                self.endpoint = None

    def _publish_truth(self) -> None:
        ep = self.endpoint
        truth = ep.ground_truth()
        self.state.truth = {
            "base_position_m": [float(v) for v in truth.base_position_m],
            "base_rpy_rad": [float(v) for v in truth.base_rpy_rad],
            "fallen": bool(truth.fallen), "distance_walked_m": float(truth.distance_walked_m),
            "sim_time_s": float(ep.sim_time_s), "ticks": int(ep.tick),
        }
        return truth

    def _apply_stiffness(self, stiffness: np.ndarray) -> None:
        apply_stiffness(self.endpoint, self._base_force, stiffness)

    def _run(self) -> None:
        ep, state, pacer = self.endpoint, self.state, self.pacer
        period_s = 1.0 / self.rate_hz
        try:
            pacer.wait_next()
            while not self._stop.is_set():
                command, stiffness = state.next_targets(float(dcm_time_ms()), period_s)
                self._apply_stiffness(stiffness)
                ep.command_joints(command)
                ep.step_tick()
                frame = ep.read_sensors()
                truth = self._publish_truth()
                state.memory = _snapshot(frame, state, truth, dcm_time_ms())
                self.ticks += 1
                pacer.wait_next()
        except BaseException as exc:
            self._error = exc
            log.exception("the simulation thread stopped")

    def wait(self, seconds: float | None = None, stop_event: threading.Event | None = None) -> None:
        """Block until ``seconds`` passed, ``stop_event`` is set or the simulation thread died."""
        wait_on_thread(self._thread, lambda: self._error, seconds=seconds, stop_event=stop_event,
                       what="the simulation thread")

    def summary(self) -> dict[str, Any]:
        state = self.state
        out: dict[str, Any] = {"url": self.url, "ticks": self.ticks}
        if self.pacer is not None:
            out.update(late=self.pacer.late, overruns=self.pacer.overruns)
        if state is not None:
            out.update(state.truth)
            out["calls"] = dict(state.calls)
        return out


def wait_on_thread(thread: threading.Thread | None, error: Any, *, seconds: float | None,
                   stop_event: threading.Event | None, what: str) -> None:
    """Block until ``seconds`` passed, ``stop_event`` is set or ``thread`` died; RuntimeError if it
    died of ``error()`` (both simulated robots' servers wait so)."""
    deadline = None if seconds is None else time.monotonic() + seconds
    while thread is not None and thread.is_alive():
        if stop_event is not None and stop_event.is_set():
            return
        if deadline is not None and time.monotonic() >= deadline:
            return
        time.sleep(0.05)
    exc = error()
    if exc is not None:
        raise RuntimeError(f"{what} stopped: {exc}") from exc


# -- helpers for tests and benchmarks: the server as a separate process -------------------
def connect_session(url: str, *, timeout_s: float = 20.0, services: Iterable[str] = ("ALMemory", "ALMotion")) -> Any:
    """A qi.Session connected to ``url`` once it serves ``services`` (polls until ``timeout_s``)."""
    qi = _require_qi()
    deadline = time.monotonic() + timeout_s
    last: Exception | None = None
    while time.monotonic() < deadline:
        session = qi.Session()
        try:
            session.connect(url)
            names = {s["name"] for s in session.services()}
            if set(services) <= names:
                return session
        except RuntimeError as exc:
            last = exc
        session.close()
        time.sleep(0.1)
    raise TimeoutError(f"no NAOqi services {sorted(services)} at {url} within {timeout_s} s ({last})")


def start_server_process(port: int, *, extra_args: Sequence[str] = (), timeout_s: float = 30.0,
                         stderr: Any = None, stdout: Any = None) -> subprocess.Popen:
    """Start ``python -m tools.cli sim naoqi --port PORT`` and return once it answers."""
    cmd = [sys.executable, "-m", "tools.cli", "sim", "naoqi", "--port", str(port), *extra_args]
    proc = subprocess.Popen(cmd, stdout=stdout if stdout is not None else subprocess.DEVNULL,
                            stderr=stderr if stderr is not None else subprocess.DEVNULL, env=dict(os.environ))
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"mrmc sim naoqi exited with {proc.returncode} before serving")
            try:
                connect_session(f"tcp://127.0.0.1:{port}", timeout_s=0.5).close()
                return proc
            except TimeoutError:
                if time.monotonic() > deadline:
                    raise
    except BaseException:
        stop_server_process(proc)
        raise


def stop_server_process(proc: subprocess.Popen, *, timeout_s: float = 5.0) -> int:
    """SIGTERM, then SIGKILL if it does not exit within ``timeout_s``."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode
