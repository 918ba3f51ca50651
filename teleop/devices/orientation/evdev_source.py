"""Linux evdev motion sensors (hid-wiimote, hid-playstation, hid-nintendo) as controllers.

The conversion from input events to an acceleration vector is a set of pure functions over
``(type, code, value)`` tuples and ``AbsInfo``, so it is tested without a device (there is
no /dev/uinput on the test machines); :class:`EvdevController` only adds finding, opening,
non-blocking reading and re-opening of the kernel devices.
"""

from __future__ import annotations

import errno
import fnmatch
import logging
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from teleop.devices.orientation.configuration_orientation import ControllerSpec
from teleop.devices.protocol import DeviceError

log = logging.getLogger(__name__)

EV_KEY = 1
EV_ABS = 3
_XYZ = ("ABS_X", "ABS_Y", "ABS_Z")
_RXYZ = ("ABS_RX", "ABS_RY", "ABS_RZ")


@dataclass(frozen=True)
class ControllerSample:
    """The newest state of one controller: acceleration (g), buttons, stick axes (-1..1)."""

    accel_g: tuple[float, float, float]
    buttons: tuple[bool, ...] = ()
    stick: tuple[float, ...] = ()


def ecode(name: str) -> int:
    """The numeric evdev code of ``name`` (e.g. "ABS_RX", "BTN_B")."""
    from evdev import ecodes

    try:
        return int(getattr(ecodes, name))
    except AttributeError:
        raise DeviceError(f"unknown evdev code {name!r}") from None


def apply_events(
    abs_state: Mapping[int, int], keys_down: frozenset[int], events: Iterable[tuple[int, int, int]]
) -> tuple[dict[int, int], frozenset[int]]:
    """Fold ``(type, code, value)`` events into the absolute-axis state and the keys held."""
    state = dict(abs_state)
    down = set(keys_down)
    for ev_type, code, value in events:
        if ev_type == EV_ABS:
            state[code] = value
        elif ev_type == EV_KEY:
            # value 2 is autorepeat: still held.
            if value:
                down.add(code)
            else:
                down.discard(code)
    return state, frozenset(down)


def accel_vector_g(
    abs_state: Mapping[int, int],
    codes: tuple[int, int, int],
    absinfo: Mapping[int, Any],
    *,
    axis_map: tuple[int, int, int] = (0, 1, 2),
    signs: tuple[float, float, float] = (1.0, 1.0, 1.0),
    default_units_per_g: float = 100.0,
) -> tuple[float, float, float]:
    """The acceleration vector in g, in the x-forward, y-left, z-up frame.

    ``absinfo[code].resolution`` is units per g (``default_units_per_g`` when 0); output axis
    i is ``signs[i] * sensor[axis_map[i]]``, which maps the sensor's own frame into ours.
    """
    sensor = []
    for code in codes:
        info = absinfo.get(code)
        res = getattr(info, "resolution", 0) or default_units_per_g
        raw = abs_state.get(code, getattr(info, "value", 0))
        sensor.append(raw / res)
    x, y, z = (signs[i] * sensor[axis_map[i]] for i in range(3))
    return x, y, z


def normalized_axis(value: int, info: Any) -> float:
    """A raw stick value mapped to [-1, 1] using its AbsInfo min/max."""
    lo, hi = info.min, info.max
    if hi <= lo:
        return 0.0
    x = 2.0 * (value - lo) / (hi - lo) - 1.0
    return min(1.0, max(-1.0, x))


def find_device(patterns: tuple[str, ...], *, what: str) -> Any:
    """Open the first evdev device whose name matches one of ``patterns`` (fnmatch)."""
    try:
        import evdev
    except ImportError as exc:  # pragma: no cover - evdev is a Linux dependency
        raise DeviceError(f"{what}: the python 'evdev' package is not installed") from exc
    seen: list[str] = []
    paths = evdev.list_devices()
    for path in paths:
        try:
            dev = evdev.InputDevice(path)
        except OSError as exc:
            seen.append(f"{path} (cannot open: {exc.strerror})")
            continue
        if any(fnmatch.fnmatchcase(dev.name, p) for p in patterns):
            return dev
        seen.append(f"{path} {dev.name!r}")
        dev.close()
    found = ", ".join(seen) if seen else "no readable /dev/input/event* devices"
    raise DeviceError(
        f"{what}: no evdev device named {' or '.join(repr(p) for p in patterns)} "
        f"(found: {found}). Pair the controller (hid-wiimote / hid-playstation / hid-nintendo "
        f"kernel driver) and make /dev/input/event* readable (group 'input')."
    )


class EvdevController:
    """One controller read from its kernel evdev devices, without blocking."""

    def __init__(self, spec: ControllerSpec, *, reopen_period_s: float = 1.0) -> None:
        self.spec = spec
        self.name = spec.name
        self.reopen_period_s = reopen_period_s
        self._accel_dev: Any = None
        self._button_dev: Any = None
        self._abs: dict[int, int] = {}
        self._keys: frozenset[int] = frozenset()
        self._absinfo: dict[int, Any] = {}
        self._accel_codes: tuple[int, int, int] = (0, 0, 0)
        self._button_codes = tuple(ecode(n) for n in spec.button_codes)
        self._stick_codes = tuple(ecode(n) for n in spec.stick_codes)
        self._next_reopen_ns = 0
        self.read_errors = 0

    def open(self) -> None:
        what = f"orientation controller {self.spec.name!r}"
        accel = find_device(self.spec.accel_devices, what=what)
        buttons = None
        try:
            if self.spec.button_devices:
                buttons = accel if any(
                    fnmatch.fnmatchcase(accel.name, p) for p in self.spec.button_devices
                ) else find_device(self.spec.button_devices, what=f"{what} buttons")
        except Exception:
            accel.close()
            raise
        self._attach(accel, buttons)

    def _attach(self, accel: Any, buttons: Any) -> None:
        caps = dict(accel.capabilities(absinfo=True)).get(EV_ABS, [])
        self._absinfo = {code: info for code, info in caps}
        if self.spec.accel_codes:
            names = self.spec.accel_codes
        else:
            names = _XYZ if ecode("ABS_X") in self._absinfo else _RXYZ
        codes = tuple(ecode(n) for n in names)
        missing = [n for n, c in zip(names, codes) if c not in self._absinfo]
        if missing:
            raise DeviceError(f"{accel.name!r} has no accelerometer axes {missing}")
        self._accel_codes = codes  # type: ignore[assignment]
        if buttons is not None and buttons is not accel:
            bcaps = dict(buttons.capabilities(absinfo=True)).get(EV_ABS, [])
            self._absinfo.update({code: info for code, info in bcaps})
        self._abs = {code: info.value for code, info in self._absinfo.items()}
        self._keys = frozenset()
        self._accel_dev, self._button_dev = accel, buttons
        log.info("orientation %s: accelerometer %r (%s)", self.name, accel.name, accel.path)

    def close(self) -> None:
        for dev in {id(d): d for d in (self._accel_dev, self._button_dev) if d is not None}.values():
            try:
                dev.close()
            except OSError:
                pass
        self._accel_dev = self._button_dev = None

    def _drain(self, dev: Any) -> list[tuple[int, int, int]]:
        events = []
        while True:
            ev = dev.read_one()
            if ev is None:
                return events
            events.append((ev.type, ev.code, ev.value))

    def read(self) -> ControllerSample | None:
        """The newest sample, or None while the controller is gone (it is looked for again)."""
        if self._accel_dev is None:
            now = time.monotonic_ns()
            if now < self._next_reopen_ns:
                return None
            self._next_reopen_ns = now + int(self.reopen_period_s * 1e9)
            try:
                self.open()
            except DeviceError:
                return None
        events: list[tuple[int, int, int]] = []
        try:
            for dev in {id(d): d for d in (self._accel_dev, self._button_dev) if d is not None}.values():
                events.extend(self._drain(dev))
        except OSError as exc:
            self.read_errors += 1
            if exc.errno in (errno.ENODEV, errno.EIO, errno.EBADF):
                log.warning("orientation %s: device gone (%s)", self.name, exc.strerror)
            self.close()
            return None
        self._abs, self._keys = apply_events(self._abs, self._keys, events)
        accel = accel_vector_g(
            self._abs, self._accel_codes, self._absinfo,
            axis_map=self.spec.axis_map, signs=self.spec.axis_signs, default_units_per_g=self.spec.default_units_per_g)
        buttons = tuple(code in self._keys for code in self._button_codes)
        stick = tuple(
            normalized_axis(self._abs.get(c, 0), self._absinfo[c]) if c in self._absinfo else 0.0
            for c in self._stick_codes
        )
        return ControllerSample(accel, buttons, stick)
