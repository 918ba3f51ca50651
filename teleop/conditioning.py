"""Per-signal conditioning: a device reading -> the values of one correction sample.

Each correction signal (thesis 4.3.1: "scaling and shifting operators on the received
signals") has a source on the device and a chain applied in this order:

    raw -> deadzone -> invert -> low-pass -> scale, offset -> clamp

The deadzone is in the source's units (axis units, or rad for orientation angles): values
within it read 0, values outside are moved towards 0 by it, so the output has no jump.
The deadman is a named button, required by default: without it the sample says
``deadman=False`` and the robot applies nothing. A disconnected device never holds it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from robot_side.common.validation import check_fields, ranged
from robot_side.link.vocabulary import signal_names
from robot_side.link.wire import MAX_CORRECTION_ABS, CorrectionSpace
from teleop.devices.protocol import ORIENTATION_ANGLES, DeviceReading
from teleop.filters import LowPass

# The signals of each correction space, in the wire's order (robot_side.link.vocabulary).
SIGNAL_NAMES: dict[CorrectionSpace, tuple[str, ...]] = {space: signal_names(space.name.lower())
                                                        for space in CorrectionSpace}

SOURCE_FORMS = (
    "axis:<index>",
    "orientation:<controller>.<roll|pitch>",
    "buttons:<plus index>,<minus index>",
    "hat:<index>.<x|y>",
    "zero",
)

MAX_SCALE_ABS = 100.0
MAX_DEADZONE = 1.0
MAX_LOWPASS_HZ = 500.0  # Nyquist of the 1 kHz stream
MAX_BUTTON = 31  # a sample carries 32 buttons (buttons_mask)

_AXIS = re.compile(r"^axis:(\d+)$")
_ORIENT = re.compile(r"^orientation:([A-Za-z_][A-Za-z0-9_]*)\.([a-z]+)$")
_BUTTONS = re.compile(r"^buttons:(\d+),(\d+)$")
_HAT = re.compile(r"^hat:(\d+)\.([xy])$")


@dataclass(frozen=True)
class SignalSource:
    """Where a correction signal comes from on the device (parsed from a profile string).

    Attributes:
        kind: "axis", "orientation", "buttons", "hat" or "zero".
        index: axis or hat index.
        controller: orientation controller ("wiimote", "nunchuk", ...).
        angle: "roll" or "pitch".
        plus: button giving +1 (buttons kind).
        minus: button giving -1 (buttons kind).
        component: hat component, "x" or "y".
    """

    kind: str
    index: int = 0
    controller: str = ""
    angle: str = ""
    plus: int = 0
    minus: int = 0
    component: str = ""

    @staticmethod
    def parse(text: str) -> SignalSource:
        """Parse e.g. "axis:0", "orientation:wiimote.roll", "buttons:4,5", "hat:0.x", "zero"."""
        text = text.strip()
        if text == "zero":
            return SignalSource("zero")
        if m := _AXIS.match(text):
            return SignalSource("axis", index=int(m[1]))
        if (m := _ORIENT.match(text)) and m[2] in ORIENTATION_ANGLES:
            return SignalSource("orientation", controller=m[1], angle=m[2])
        if m := _BUTTONS.match(text):
            return SignalSource("buttons", plus=int(m[1]), minus=int(m[2]))
        if m := _HAT.match(text):
            return SignalSource("hat", index=int(m[1]), component=m[2])
        raise ValueError(f"source {text!r}: allowed forms {', '.join(SOURCE_FORMS)}")

    def __str__(self) -> str:
        if self.kind == "axis":
            return f"axis:{self.index}"
        if self.kind == "orientation":
            return f"orientation:{self.controller}.{self.angle}"
        if self.kind == "buttons":
            return f"buttons:{self.plus},{self.minus}"
        if self.kind == "hat":
            return f"hat:{self.index}.{self.component}"
        return "zero"

    def available(self, reading: DeviceReading) -> bool:
        """Whether a connected reading carries this source."""
        if self.kind == "axis":
            return self.index < len(reading.axes)
        if self.kind == "orientation":
            return self.controller in reading.orientation_rad
        if self.kind == "buttons":
            return max(self.plus, self.minus) < len(reading.buttons)
        if self.kind == "hat":
            return self.index < len(reading.hats)
        return True

    def read(self, reading: DeviceReading) -> float:
        """The raw value; 0.0 where the reading lacks the source (e.g. disconnected)."""
        if self.kind == "axis":
            return reading.axes[self.index] if self.index < len(reading.axes) else 0.0
        if self.kind == "orientation":
            angles = reading.orientation_rad.get(self.controller)
            return float(angles[self.angle]) if angles else 0.0
        if self.kind == "buttons":
            b = reading.buttons
            up = self.plus < len(b) and b[self.plus]
            down = self.minus < len(b) and b[self.minus]
            return float(up) - float(down)
        if self.kind == "hat":
            if self.index >= len(reading.hats):
                return 0.0
            x, y = reading.hats[self.index]
            return float(x if self.component == "x" else y)
        return 0.0


@dataclass(frozen=True)
class SignalConfig:
    """One correction signal's source and conditioning.

    Attributes:
        name: the signal, e.g. "C_roll_left" (see SIGNAL_NAMES).
        source: where it comes from on the device.
        scale: multiplies the conditioned source (thesis gamma = 0.1 for Wiimote angles).
        offset: added after scaling, in correction units (rad or m).
        deadzone: in source units; within it the signal is 0.
        invert: negate the source (before the low-pass and the scale).
        clamp: the output is limited to [-clamp, clamp] (<= wire.MAX_CORRECTION_ABS).
        lowpass_hz: first-order low-pass cutoff on the source; 0 = no filter.
    """

    name: str
    source: SignalSource
    scale: float = ranged(1.0, -MAX_SCALE_ABS, MAX_SCALE_ABS, "factor")
    offset: float = ranged(0.0, -MAX_CORRECTION_ABS, MAX_CORRECTION_ABS, "rad or m")
    deadzone: float = ranged(0.0, 0.0, MAX_DEADZONE, "source units")
    invert: bool = False
    clamp: float = ranged(MAX_CORRECTION_ABS, 0.0, MAX_CORRECTION_ABS, "rad or m", low_open=True)
    lowpass_hz: float = ranged(0.0, 0.0, MAX_LOWPASS_HZ, "Hz, 0 = off")

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class DeadmanConfig:
    """The deadman: a button the teacher holds while correcting.

    Attributes:
        required: if False the deadman counts as held whenever the device is connected.
        button: index into ``DeviceReading.buttons``.
    """

    required: bool = True
    button: int = ranged(0, 0, MAX_BUTTON, "button index")

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class Conditioned:
    """One conditioned sample, ready for the wire, plus the raw values the view shows."""

    t_mono_ns: int
    values: tuple[float, ...]
    raw: tuple[float, ...]
    deadman: bool
    buttons: int
    connected: bool


def apply_deadzone(x: float, deadzone: float) -> float:
    if abs(x) <= deadzone:
        return 0.0
    return x - math.copysign(deadzone, x)


def buttons_mask(buttons: tuple[bool, ...]) -> int:
    mask = 0
    for i, pressed in enumerate(buttons[:32]):
        if pressed:
            mask |= 1 << i
    return mask


@dataclass
class Conditioner:
    """Turns device readings into correction values with the profile's signal chain."""

    space: CorrectionSpace
    signals: tuple[SignalConfig, ...]
    deadman: DeadmanConfig = field(default_factory=DeadmanConfig)

    def __post_init__(self) -> None:
        names = tuple(s.name for s in self.signals)
        if names != SIGNAL_NAMES[self.space]:
            raise ValueError(f"signals {names} != {SIGNAL_NAMES[self.space]} for {self.space.name}")
        self._filters = [LowPass(s.lowpass_hz) if s.lowpass_hz > 0 else None for s in self.signals]
        self.non_finite = 0

    def missing_sources(self, reading: DeviceReading) -> list[str]:
        """Sources (and the deadman button) a connected reading does not carry."""
        out = [f"{s.name}: {s.source}" for s in self.signals if not s.source.available(reading)]
        if self.deadman.required and self.deadman.button >= len(reading.buttons):
            out.append(f"deadman: button {self.deadman.button}")
        return out

    def __call__(self, reading: DeviceReading) -> Conditioned:
        raw_values = []
        values = []
        for sig, lp in zip(self.signals, self._filters):
            x = sig.source.read(reading) if reading.connected else 0.0
            if not math.isfinite(x):
                self.non_finite += 1
                x = 0.0
            raw_values.append(x)
            x = apply_deadzone(x, sig.deadzone)
            if sig.invert:
                x = -x
            if lp is not None:
                if reading.connected:
                    x = lp.update(x, reading.t_mono_ns)
                else:
                    lp.reset()
            y = sig.scale * x + sig.offset if reading.connected else 0.0
            limit = min(sig.clamp, MAX_CORRECTION_ABS)
            values.append(min(limit, max(-limit, y)))
        if not reading.connected:
            deadman = False
        elif self.deadman.required:
            b = reading.buttons
            deadman = self.deadman.button < len(b) and bool(b[self.deadman.button])
        else:
            deadman = True
        return Conditioned(
            reading.t_mono_ns, tuple(values), tuple(raw_values), deadman,
            buttons_mask(reading.buttons) if reading.connected else 0, reading.connected)
