"""The input-device contract: every teacher device is a context manager that is polled.

A device is sampled by the publisher's 1 kHz loop, in the thread that opened it (pygame
devices must pump SDL events in the thread that owns pygame). ``poll()`` never blocks: it
returns the newest state the device knows, and says ``connected=False`` while the device is
gone (unplugged, out of range), so the stream can report that no deadman is held.

Optional abilities are separate protocols (:class:`RobotStateObserver`), never no-op methods.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from robot_side.link.wire import RobotState

# Controller -> {"roll": rad, "pitch": rad}; the angle names a profile may refer to.
ORIENTATION_ANGLES = ("roll", "pitch")


class DeviceError(RuntimeError):
    """A device that cannot be opened or read; the message says what was looked for."""


@dataclass(frozen=True)
class DeviceReading:
    """One sample of a teacher device.

    Attributes:
        t_mono_ns: ``time.monotonic_ns()`` when the sample was taken.
        connected: False while the device is gone; then axes/buttons are empty or neutral and
            the stream must not report a deadman.
        axes: analog axes, each in [-1, 1].
        buttons: pressed state of each button, by index.
        hats: (x, y) of each hat, each in {-1, 0, 1}.
        orientation_rad: per controller (e.g. "wiimote", "nunchuk") its roll and pitch in rad
            (right-hand frame, thesis 4.3.1); empty for devices without orientation.
    """

    t_mono_ns: int
    connected: bool
    axes: tuple[float, ...] = ()
    buttons: tuple[bool, ...] = ()
    hats: tuple[tuple[int, int], ...] = ()
    orientation_rad: Mapping[str, Mapping[str, float]] = field(default_factory=dict)


@runtime_checkable
class InputDevice(Protocol):
    """A teacher input device.

    Use as a context manager: ``__enter__`` opens the hardware (or fails with
    :class:`DeviceError`), ``__exit__`` releases it, also on exceptions.

    Attributes:
        name: short device name, as in the ``DEVICES`` table.
    """

    name: str

    def __enter__(self) -> InputDevice: ...

    def __exit__(self, *exc: object) -> None: ...

    def poll(self) -> DeviceReading:
        """Return the newest reading without blocking; never raises for a missing device."""
        ...


@runtime_checkable
class RobotStateObserver(Protocol):
    """A device that reacts to the robot's state broadcast (e.g. the scripted teacher)."""

    def observe_state(self, state: RobotState, t_recv_mono_ns: int) -> None:
        """Hand over the newest robot state; must not block."""
        ...


@runtime_checkable
class ReportsCounters(Protocol):
    """A device with its own counters for the exit summary (plug events, state use, ...)."""

    def counters(self) -> dict[str, int]:
        """Counter name -> value; JSON-able."""
        ...


@runtime_checkable
class UsesKeys(Protocol):
    """A device read from the keyboard: the keys it steers with (pygame key names), so that
    a view sharing its window does not also act on them (the teleop window's advice keys)."""

    @property
    def keys_in_use(self) -> frozenset[str]: ...


def check_device(device: InputDevice, *, polls: int = 20) -> list[DeviceReading]:
    """Conformance check for an input device (opens, polls and closes it).

    Raises AssertionError naming the first broken rule; returns the readings taken.
    """
    assert isinstance(device, InputDevice), f"{type(device).__name__} is not an InputDevice"
    assert isinstance(device.name, str) and device.name, "device.name must be a non-empty str"
    readings: list[DeviceReading] = []
    with device as opened:
        assert opened is device, "__enter__ must return the device itself"
        last_t = -1
        for _ in range(polls):
            r = device.poll()
            assert isinstance(r, DeviceReading), f"poll() returned {type(r).__name__}"
            assert isinstance(r.t_mono_ns, int) and r.t_mono_ns >= last_t, "t_mono_ns must not go back"
            last_t = r.t_mono_ns
            assert isinstance(r.connected, bool), "connected must be a bool"
            for i, a in enumerate(r.axes):
                assert isinstance(a, float) and math.isfinite(a) and -1.0 <= a <= 1.0, f"axes[{i}]={a!r}"
            for i, b in enumerate(r.buttons):
                assert isinstance(b, bool), f"buttons[{i}]={b!r} is not a bool"
            assert len(r.buttons) <= 32, "at most 32 buttons fit the wire's bitmask"
            for i, h in enumerate(r.hats):
                assert len(h) == 2 and all(v in (-1, 0, 1) for v in h), f"hats[{i}]={h!r}"
            for ctrl, angles in r.orientation_rad.items():
                assert isinstance(ctrl, str) and ctrl, "orientation controller names are strings"
                assert set(angles) == set(ORIENTATION_ANGLES), f"{ctrl}: angles {sorted(angles)}"
                for k, v in angles.items():
                    assert math.isfinite(v) and abs(v) <= math.pi + 1e-9, f"{ctrl}.{k}={v!r}"
            if not r.connected:
                assert not any(r.buttons), "a disconnected device reports no pressed button"
            readings.append(r)
    return readings

