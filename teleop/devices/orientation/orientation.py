"""The Wiimote-style orientation device: per controller a filtered roll and pitch."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Protocol

from teleop.devices.orientation.configuration_orientation import OrientationConfig
from teleop.devices.orientation.evdev_source import ControllerSample, EvdevController
from teleop.devices.orientation.gravity import roll_pitch_from_accel
from teleop.devices.protocol import DeviceReading
from teleop.filters import LowPass


class MotionSource(Protocol):
    """One controller's motion sensor: the kernel device, or a synthetic one for tests."""

    name: str

    def open(self) -> None: ...

    def close(self) -> None: ...

    def read(self) -> ControllerSample | None: ...


class OrientationDevice:
    """Roll and pitch of each configured controller (thesis: Nunchuk = left, Wiimote = right).

    The reading is connected only while every controller is; the buttons of all controllers
    are concatenated in config order (button 0 = the Wiimote's B trigger, the deadman).
    """

    name = "wiimote"

    def __init__(
        self, config: OrientationConfig | None = None, *, sources: Sequence[MotionSource] | None = None
    ) -> None:
        self.config = config or OrientationConfig()
        self._sources: list[MotionSource] = list(sources) if sources is not None else [
            EvdevController(spec, reopen_period_s=self.config.reopen_period_s)
            for spec in self.config.controllers
        ]
        self._filters = {s.name: [LowPass(self.config.cutoff_hz) for _ in range(3)] for s in self._sources}
        self._n_buttons = [len(c.button_codes) for c in self.config.controllers]
        self._n_stick = [len(c.stick_codes) for c in self.config.controllers]
        self._opened: list[MotionSource] = []

    def __enter__(self) -> OrientationDevice:
        try:
            for s in self._sources:
                s.open()  # raises DeviceError naming what was looked for
                self._opened.append(s)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        while self._opened:
            self._opened.pop().close()

    def counters(self) -> dict[str, int]:
        return {f"{s.name}_read_errors": int(getattr(s, "read_errors", 0)) for s in self._sources}

    def poll(self) -> DeviceReading:
        t = time.monotonic_ns()
        orientation: dict[str, dict[str, float]] = {}
        buttons: list[bool] = []
        axes: list[float] = []
        connected = True
        for i, source in enumerate(self._sources):
            sample = source.read()
            n_b = self._n_buttons[i] if i < len(self._n_buttons) else 0
            n_s = self._n_stick[i] if i < len(self._n_stick) else 0
            if sample is None:
                connected = False
                for f in self._filters[source.name]:
                    f.reset()  # a re-found controller starts from its own first sample
                buttons.extend([False] * n_b)
                axes.extend([0.0] * n_s)
                continue
            fx, fy, fz = self._filters[source.name]
            ax, ay, az = (fx.update(sample.accel_g[0], t), fy.update(sample.accel_g[1], t),
                          fz.update(sample.accel_g[2], t))
            roll, pitch = roll_pitch_from_accel(ax, ay, az)
            orientation[source.name] = {"roll": roll, "pitch": pitch}
            buttons.extend((tuple(sample.buttons) + (False,) * n_b)[:n_b])
            axes.extend((tuple(sample.stick) + (0.0,) * n_s)[:n_s])
        if not connected:
            # Half a Wiimote+Nunchuk pair is not a teacher: no orientation, no deadman.
            return DeviceReading(t, False, tuple(axes), (False,) * len(buttons), ())
        return DeviceReading(t, True, tuple(axes), tuple(buttons), (), orientation)
