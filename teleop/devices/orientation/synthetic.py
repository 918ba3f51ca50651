"""Shipped fakes: an accelerometer at a commanded roll/pitch, and a device made of them."""

from __future__ import annotations

import math
import random
from collections.abc import Callable

from teleop.devices.orientation.configuration_orientation import OrientationConfig
from teleop.devices.orientation.evdev_source import ControllerSample
from teleop.devices.orientation.gravity import accel_from_roll_pitch
from teleop.devices.orientation.orientation import OrientationDevice

# t_s -> (roll_rad, pitch_rad)
AngleSchedule = Callable[[float], tuple[float, float]]


class SyntheticAccelerometer:
    """A controller at rest at the angles ``schedule(t_s)`` returns, with Gaussian noise (g)."""

    def __init__(
        self,
        name: str,
        schedule: AngleSchedule | tuple[float, float] = (0.0, 0.0),
        *,
        noise_g: float = 0.0,
        n_buttons: int = 0,
        seed: int = 0,
        clock: Callable[[], float] | None = None,
    ) -> None:
        import time

        self.name = name
        self._schedule = schedule if callable(schedule) else (lambda _t, s=schedule: s)
        self.noise_g = noise_g
        self.buttons: list[bool] = [False] * n_buttons
        self.connected = True
        self._rng = random.Random(seed)
        self._clock = clock or time.monotonic
        self._t0 = self._clock()

    def open(self) -> None:
        self._t0 = self._clock()

    def close(self) -> None:
        pass

    def vector(self, t_s: float) -> tuple[float, float, float]:
        roll, pitch = self._schedule(t_s)
        ax, ay, az = accel_from_roll_pitch(roll, pitch)
        n = self.noise_g
        if n:
            g = self._rng.gauss
            ax, ay, az = ax + g(0, n), ay + g(0, n), az + g(0, n)
        return ax, ay, az

    def read(self) -> ControllerSample | None:
        if not self.connected:
            return None
        return ControllerSample(self.vector(self._clock() - self._t0), tuple(self.buttons))


class SyntheticOrientationDevice(OrientationDevice):
    """The orientation device fed by synthetic accelerometers (default: Wiimote + Nunchuk)."""

    name = "synthetic_orientation"

    def __init__(
        self,
        config: OrientationConfig | None = None,
        *,
        noise_g: float = 0.02,
        schedules: dict[str, AngleSchedule | tuple[float, float]] | None = None,
    ) -> None:
        config = config or OrientationConfig()
        default: dict[str, AngleSchedule | tuple[float, float]] = {
            "wiimote": lambda t: (0.3 * math.sin(2 * math.pi * 0.5 * t), 0.1),
            "nunchuk": lambda t: (-0.2, 0.2 * math.sin(2 * math.pi * 0.25 * t)),
        }
        default.update(schedules or {})
        self.accelerometers = [
            SyntheticAccelerometer(c.name, default.get(c.name, (0.0, 0.0)), noise_g=noise_g,
                                   n_buttons=len(c.button_codes), seed=i)
            for i, c in enumerate(config.controllers)
        ]
        super().__init__(config, sources=self.accelerometers)
