"""The scripted teacher: a stand-in for a person with a Wiimote, for tests, demos, experiments."""

from __future__ import annotations

import math
import time
from collections import deque

from robot_side.link.vocabulary import MODEL_SENSOR_NAMES
from robot_side.link.wire import RobotState
from teleop.devices.protocol import DeviceReading
from teleop.devices.scripted.configuration_scripted import ScriptedConfig

_ANGLE_X = MODEL_SENSOR_NAMES.index("AngleX")
_ANGLE_Y = MODEL_SENSOR_NAMES.index("AngleY")
N_AXES = 4  # [roll_left, pitch_left, roll_right, pitch_right] tilt, rad
N_BUTTONS = 1  # button 0: the deadman


def _clip(x: float) -> float:
    return min(1.0, max(-1.0, x))


class ScriptedTeacher:
    """Corrections from a time schedule or, for "balance", from the robot's torso angles.

    Implements :class:`~teleop.devices.protocol.RobotStateObserver`: the publisher hands it
    each robot state broadcast it receives.
    """

    name = "scripted"

    def __init__(self, config: ScriptedConfig | None = None, *, script: str | None = None) -> None:
        if script is not None:
            from dataclasses import replace

            config = replace(config or ScriptedConfig(), script=script)
        self.config = config or ScriptedConfig()
        self._t0_ns = 0
        # (t_recv_ns, AngleX, AngleY, fallen), newest last; long enough for the reaction delay.
        self._states: deque[tuple[int, float, float, bool]] = deque(maxlen=512)
        # When the first robot state arrived: the balance script's schedule starts there.
        self._first_state_ns: int | None = None
        self.states_seen = 0
        self.used_state_ticks = 0
        self.fallback_ticks = 0

    def __enter__(self) -> ScriptedTeacher:
        self._t0_ns = time.monotonic_ns()
        self._states.clear()
        self._first_state_ns = None
        return self

    def __exit__(self, *exc: object) -> None:
        self._states.clear()

    def observe_state(self, state: RobotState, t_recv_mono_ns: int) -> None:
        if len(state.sensors) <= _ANGLE_Y:
            return  # a state without the torso angles cannot be reacted to
        self.states_seen += 1
        if self._first_state_ns is None:
            self._first_state_ns = int(t_recv_mono_ns)
        self._states.append(
            (t_recv_mono_ns, state.sensors[_ANGLE_X], state.sensors[_ANGLE_Y], state.fallen))

    def in_window(self, t_s: float) -> bool:
        """Whether ``t_s`` (since start) lies in a scheduled intervention window."""
        c = self.config
        if t_s < c.start_delay_s:
            return False
        phase = (t_s - c.start_delay_s) % (c.window_on_s + c.window_off_s)
        return phase < c.window_on_s

    def _delayed_state(self, now_ns: int) -> tuple[float, float, bool] | None:
        c = self.config
        if not self._states or now_ns - self._states[-1][0] > c.state_timeout_s * 1e9:
            return None
        cutoff = now_ns - int(c.reaction_delay_s * 1e9)
        chosen = None
        for t, ax, ay, fallen in self._states:
            if t > cutoff:
                break
            chosen = (ax, ay, fallen)
        return chosen

    def _sine(self, t_s: float) -> tuple[float, ...]:
        c = self.config
        s = c.amplitude * math.sin(2 * math.pi * c.frequency_hz * (t_s - c.start_delay_s))
        # Sway both hip rolls together; a smaller pitch at the same phase.
        return (s, 0.5 * s, s, 0.5 * s)

    def _step(self, t_s: float) -> tuple[float, ...]:
        c = self.config
        k = int((t_s - c.start_delay_s) // (c.window_on_s + c.window_off_s))
        s = c.amplitude * (1.0 if k % 2 == 0 else -1.0)
        return (s, 0.0, s, 0.0)

    def command(self, t_s: float, now_ns: int) -> tuple[tuple[float, ...], bool]:
        """The (axes, deadman) the teacher gives at ``t_s`` since start."""
        c = self.config
        if c.script == "idle":
            return (0.0,) * N_AXES, False
        state = self._delayed_state(now_ns) if c.script == "balance" else None
        # With the robot in sight, the balance script's schedule runs from the first robot
        # state: a person waits start_delay_s after the robot appears, however long they held
        # the controller before. Otherwise it runs from the teacher's own start.
        window = self.in_window(t_s if state is None else max(0.0, (now_ns - self._first_state_ns) * 1e-9))
        if c.script == "step":
            return (self._step(t_s) if window else (0.0,) * N_AXES), window
        if state is None:  # sine, or balance's fallback while no robot state arrives
            if c.script == "balance":
                self.fallback_ticks += 1
            return (self._sine(t_s) if window else (0.0,) * N_AXES), window
        angle_x, angle_y, fallen = state
        self.used_state_ticks += 1
        if fallen:
            return (0.0,) * N_AXES, False  # nothing to correct on the ground
        leaning = max(abs(angle_x), abs(angle_y)) > c.lean_threshold_rad
        if not (window or leaning):
            return (0.0,) * N_AXES, False
        roll = _clip(-c.gain * angle_x)
        pitch = _clip(-c.gain * angle_y)
        return (roll, pitch, roll, pitch), True

    def counters(self) -> dict[str, int]:
        return {"states_seen": self.states_seen, "used_state_ticks": self.used_state_ticks,
                "fallback_ticks": self.fallback_ticks}

    def poll(self) -> DeviceReading:
        now = time.monotonic_ns()
        axes, deadman = self.command((now - self._t0_ns) * 1e-9, now)
        return DeviceReading(now, True, tuple(float(a) for a in axes), (bool(deadman),))
