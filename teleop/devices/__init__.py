"""Teacher input devices, chosen by name from an explicit table of lazy ``module:Class`` strings.

Nothing is imported until :func:`device_class` (or :func:`create_device`) names a device, so
``mrmc teleop --device scripted`` never pays for pygame or evdev.
"""

from __future__ import annotations

from typing import Any

from robot_side.common.lazy import resolve
from teleop.devices.protocol import (
    DeviceError,
    DeviceReading,
    InputDevice,
    ReportsCounters,
    RobotStateObserver,
    check_device,
)

# name -> "module:Class"; the CLI's --device choices. Fakes for tests sit beside each device.
DEVICES: dict[str, str] = {
    "gamepad": "teleop.devices.gamepad.gamepad:Gamepad",
    "wiimote": "teleop.devices.orientation.orientation:OrientationDevice",
    "keyboard": "teleop.devices.keyboard.keyboard:Keyboard",
    "scripted": "teleop.devices.scripted.scripted:ScriptedTeacher",
    "walk_teacher": "teleop.devices.scripted.walk_teacher_device:WalkTeacherDevice",
}

# Shipped fakes, registered the same way so the conformance test runs over them too.
FAKE_DEVICES: dict[str, str] = {
    "synthetic_orientation": "teleop.devices.orientation.synthetic:SyntheticOrientationDevice",
}


def device_class(name: str) -> type:
    """Import and return the class registered under ``name`` in DEVICES or FAKE_DEVICES."""
    spec = DEVICES.get(name) or FAKE_DEVICES.get(name)
    if spec is None:
        raise DeviceError(f"unknown device {name!r}; allowed: {sorted(DEVICES)}")
    return resolve(spec, what="device")


def create_device(name: str, **options: Any) -> InputDevice:
    """Build the named device with its default config (or ``options`` for its constructor)."""
    return device_class(name)(**options)


__all__ = [
    "DEVICES",
    "FAKE_DEVICES",
    "DeviceError",
    "DeviceReading",
    "InputDevice",
    "ReportsCounters",
    "RobotStateObserver",
    "check_device",
    "create_device",
    "device_class",
]
