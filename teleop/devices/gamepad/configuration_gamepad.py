"""Configuration of the pygame gamepad device."""

from __future__ import annotations

from dataclasses import dataclass

from robot_side.common.validation import check_fields, ranged


@dataclass(frozen=True)
class GamepadConfig:
    """Which joystick to use.

    Attributes:
        index: use the index-th attached joystick that matches ``name_contains`` (0 = first).
        name_contains: only joysticks whose name contains this text (case-insensitive); "" = any.
        plug_wait_s: how long to wait at start for one to be plugged in.
    """

    # Use the index-th matching joystick; a re-plugged one is picked up again by the same rule.
    index: int = ranged(0, 0, None, "joystick index")
    # Case-insensitive filter on the joystick's name; empty matches every joystick.
    name_contains: str = ""
    # At start, wait this long for a matching joystick to be plugged in, then give up (DeviceError,
    # as the Wiimote does when it finds none). Once found, unplug and re-plug are survived.
    plug_wait_s: float = ranged(5.0, 0.0, 600.0, "s")

    def __post_init__(self) -> None:
        check_fields(self)
