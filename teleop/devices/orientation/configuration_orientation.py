"""Configuration of the orientation device: which motion sensors, how filtered."""

from __future__ import annotations

from dataclasses import dataclass, field

from robot_side.common.validation import check_fields, ranged


@dataclass(frozen=True)
class ControllerSpec:
    """One controller whose accelerometer gives a roll and a pitch.

    Attributes:
        name: the name profiles use ("wiimote" -> "orientation:wiimote.roll").
        accel_devices: fnmatch patterns of evdev device names carrying its accelerometer.
        accel_codes: ABS codes of the x, y, z acceleration, or () to take ABS_X/Y/Z when the
            device has them and ABS_RX/RY/RZ otherwise (the original hid-wiimote uses RX/RY/RZ).
        axis_map: output axis i (x forward, y left, z up: a right-hand frame) is sensor axis
            ``axis_map[i]`` of ``accel_codes`` ...
        axis_signs: ... times ``axis_signs[i]``.
        default_units_per_g: scale when the kernel reports no resolution (hid-wiimote).
        button_devices: fnmatch patterns of the evdev device carrying its buttons.
        button_codes: evdev key names, in the order they appear in ``DeviceReading.buttons``.
        stick_codes: ABS names of an analog stick, appended to ``DeviceReading.axes``.
    """

    name: str
    accel_devices: tuple[str, ...]
    accel_codes: tuple[str, ...] = ()
    axis_map: tuple[int, int, int] = (0, 1, 2)
    axis_signs: tuple[float, float, float] = (1.0, 1.0, 1.0)
    default_units_per_g: float = ranged(100.0, 0.0, None, "sensor units per g", low_open=True)
    button_devices: tuple[str, ...] = ()
    button_codes: tuple[str, ...] = ()
    stick_codes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if sorted(self.axis_map) != [0, 1, 2]:
            raise ValueError(f"ControllerSpec {self.name!r}: axis_map {self.axis_map}; allowed: a permutation of (0, 1, 2)")
        if any(s not in (-1.0, 1.0) for s in self.axis_signs):
            raise ValueError(f"ControllerSpec {self.name!r}: axis_signs {self.axis_signs}; allowed: each +1 or -1")
        check_fields(self)


# hid-wiimote (thesis setup): the Wiimote is the right hand, its B trigger is button 0 (the
# deadman); the Nunchuk is the left hand, its Z and C follow, its stick gives axes 0 and 1.
# hid-wiimote passes the sensor's own axes through (wiibrew: X left, Y forward, Z up), so
# x forward = sensor Y, y left = sensor X. Not yet checked against a real Wiimote: if rolling
# right reads as a negative roll, flip the sign here rather than in the profiles.
_WII_AXIS_MAP = (1, 0, 2)
WIIMOTE = ControllerSpec(
    name="wiimote",
    accel_devices=("Nintendo Wii Remote Accelerometer",),
    axis_map=_WII_AXIS_MAP,
    button_devices=("Nintendo Wii Remote",),
    button_codes=("BTN_B", "BTN_A", "BTN_1", "BTN_2", "KEY_PREVIOUS", "KEY_NEXT", "BTN_MODE"),
)
NUNCHUK = ControllerSpec(
    name="nunchuk",
    accel_devices=("Nintendo Wii Remote Nunchuk",),
    axis_map=_WII_AXIS_MAP,
    button_devices=("Nintendo Wii Remote Nunchuk",),
    button_codes=("BTN_Z", "BTN_C"),
    stick_codes=("ABS_HAT0X", "ABS_HAT0Y"),
)
# A single DualShock/DualSense (hid-playstation) or Switch controller (hid-nintendo).
PLAYSTATION = ControllerSpec(
    name="playstation", accel_devices=("* Motion Sensors",), accel_codes=("ABS_X", "ABS_Y", "ABS_Z"))
SWITCH = ControllerSpec(
    name="switch", accel_devices=("* IMU",), accel_codes=("ABS_X", "ABS_Y", "ABS_Z"))

# --motion-sensors choices of `mrmc teleop --device wiimote`.
CONTROLLER_PRESETS: dict[str, tuple[ControllerSpec, ...]] = {
    "wiimote_nunchuk": (WIIMOTE, NUNCHUK),
    "wiimote": (WIIMOTE,),
    "playstation": (PLAYSTATION,),
    "switch": (SWITCH,),
}


@dataclass(frozen=True)
class OrientationConfig:
    """The orientation device.

    Attributes:
        controllers: the controllers read, in order; their buttons are concatenated.
        cutoff_hz: first-order low-pass cutoff on the gravity vector (hand tremor is 4-12 Hz).
        reopen_period_s: how often a lost controller is looked for again.
    """

    controllers: tuple[ControllerSpec, ...] = field(default=(WIIMOTE, NUNCHUK))
    # Low-pass on the accelerometer vector before the angles: hand tremor sits at 4-12 Hz.
    cutoff_hz: float = ranged(5.0, 0.0, None, "Hz", low_open=True)
    # A Bluetooth controller that drops out is looked for again this often.
    reopen_period_s: float = 1.0

    def __post_init__(self) -> None:
        if not self.controllers:
            raise ValueError("OrientationConfig.controllers must name at least one controller")
        check_fields(self)
        names = [c.name for c in self.controllers]
        if len(set(names)) != len(names):
            raise ValueError(f"OrientationConfig.controllers: duplicate names {names}")
