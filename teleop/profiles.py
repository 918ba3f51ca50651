"""Named teacher profiles: which device signal drives which correction, and how conditioned.

A profile is a TOML file (thesis 4.3.1: "all coefficient and correction source associations
are stored in a config file ... multiple config files"). The shipped ones live in
``teleop/profiles/``; ``--profile`` takes a shipped NAME or a FILE path::

    name = "gamepad_joint"              # optional, defaults to the file name
    description = "..."
    device = "gamepad"                  # the device it is written for
    space = "joint"                     # joint | task  (wire CorrectionSpace)

    [deadman]
    required = true                     # no deadman -> the robot applies nothing
    button = 5

    [stop]
    button = 1                          # emergency STOP (robot_side.safety.emergency_stop): pressing it
                                        # sends STOP; every shipped profile has one

    [signals.C_roll_left]               # one table per signal of the space, all of them
    source = "axis:0"                   # axis:N | orientation:CTRL.roll|pitch | buttons:P,M | hat:N.x|y | zero
    scale = 0.1
    offset = 0.0
    deadzone = 0.08
    invert = false
    clamp = 0.2
    lowpass_hz = 0.0                    # 0 = off

Loading validates everything; an error names the file, the key and what is allowed.

Signal names are ``robot_side.link.vocabulary``'s: joint space ``C_roll_left, C_pitch_left,
C_roll_right, C_pitch_right`` (rad), task space ``C_x_left, C_y_left, C_x_right, C_y_right`` (m).
Profiles written before the names were one say ``x_left, y_left, x_right, y_right`` for the task
space; those load as the ``C_`` names (``x_left`` -> ``C_x_left``, and so on).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from robot_side.common.validation import ConfigError, load_section, ranged, read_toml
from robot_side.link.vocabulary import current_signal_name
from robot_side.link.wire import CorrectionSpace
from teleop.conditioning import (
    MAX_BUTTON,
    SIGNAL_NAMES,
    SOURCE_FORMS,
    Conditioner,
    DeadmanConfig,
    SignalConfig,
    SignalSource,
)

PROFILE_DIR = Path(__file__).resolve().parent / "profiles"
SPACES = {"joint": CorrectionSpace.JOINT, "task": CorrectionSpace.TASK}
# Devices a profile may be written for (teleop.devices.DEVICES plus "any").
PROFILE_DEVICES = ("gamepad", "wiimote", "keyboard", "scripted", "walk_teacher", "any")
# Profile per device when --profile is not given.
DEFAULT_PROFILES = {
    "gamepad": "gamepad_joint",
    "wiimote": "wiimote_nunchuk_joint",
    "keyboard": "keyboard_joint",
    "scripted": "scripted_joint",
    "walk_teacher": "walk_teacher_joint",
}

_TOP_KEYS = ("name", "description", "device", "space", "deadman", "stop", "signals")


class ProfileError(ConfigError):
    """A profile that cannot be used; the message names the file, the key and what is allowed.

    The values of its tables ([deadman], [stop], [signals.NAME]) are checked by the fields'
    own ranges (``robot_side.common.validation``), worded as every config's are.
    """

    @classmethod
    def of(cls, file: str, key: str, problem: str, allowed: str) -> ProfileError:
        return cls(f"{file}: {key}: {problem}; allowed: {allowed}")


@dataclass(frozen=True)
class StopConfig:
    """The ``[stop]`` table.

    Attributes:
        button: the device button that sends an emergency STOP (robot_side.safety.emergency_stop).
    """

    button: int = ranged(0, 0, MAX_BUTTON, "button index")


@dataclass(frozen=True)
class Profile:
    """A validated teacher profile.

    Attributes:
        name: profile name (file stem unless the file says otherwise).
        description: one line for humans.
        device: the device kind it is written for ("any" for every device).
        space: the wire CorrectionSpace its values are in.
        deadman: the deadman button rule.
        signals: one SignalConfig per signal, in the space's wire order.
        path: the file it was loaded from.
        stop_button: the device button that sends an emergency STOP, or None.
    """

    name: str
    description: str
    device: str
    space: CorrectionSpace
    deadman: DeadmanConfig
    signals: tuple[SignalConfig, ...]
    path: str
    stop_button: int | None = None

    def conditioner(self) -> Conditioner:
        """A fresh conditioner (its filters start empty)."""
        return Conditioner(self.space, self.signals, self.deadman)


def available_profiles() -> list[str]:
    """Names of the shipped profiles."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


def resolve_profile_path(name_or_file: str) -> Path:
    """A shipped profile NAME or a FILE path -> the file."""
    p = Path(name_or_file)
    if p.suffix == ".toml" or p.exists() or "/" in name_or_file:
        return p
    shipped = PROFILE_DIR / f"{name_or_file}.toml"
    if not shipped.exists():
        raise ProfileError.of(
            name_or_file, "--profile", "no such shipped profile or file",
            f"a .toml file or one of {available_profiles()}")
    return shipped


def _unknown(file: str, where: str, table: dict[str, Any], allowed: tuple[str, ...]) -> None:
    for key in table:
        if key not in allowed:
            raise ProfileError.of(file, f"{where}{key}", "unknown key", f"{list(allowed)}")


def _current_signal_names(file: str, tables: dict[str, Any]) -> dict[str, Any]:
    """The signal tables under today's names: an old name (``x_left``, robot_side.link.vocabulary's
    OLD_SIGNAL_NAMES) reads as its current one (``C_x_left``); both in one file is an error."""
    out: dict[str, Any] = {}
    written_as: dict[str, str] = {}
    for key, table in tables.items():
        name = current_signal_name(key)
        if name in out:
            raise ProfileError.of(file, f"signals.{key}", f"names the same signal as signals.{written_as[name]}",
                                  "one table per signal")
        out[name], written_as[name] = table, key
    return out


def _str(file: str, key: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ProfileError.of(file, key, f"{value!r} is not a string", "a string")
    return value


def parse_profile(data: dict[str, Any], *, file: str, default_name: str) -> Profile:
    """Validate a parsed TOML document into a Profile (``file`` is named in errors)."""
    try:
        return _parse_profile(data, file=file, default_name=default_name)
    except ProfileError:
        raise
    except ConfigError as exc:  # a table's value, in the words of every config's errors
        raise ProfileError(str(exc)) from None


def _parse_profile(data: dict[str, Any], *, file: str, default_name: str) -> Profile:
    _unknown(file, "", data, _TOP_KEYS)
    name = _str(file, "name", data.get("name", default_name))
    description = _str(file, "description", data.get("description", ""))
    device = _str(file, "device", data.get("device", "any"))
    if device not in PROFILE_DEVICES:
        raise ProfileError.of(file, "device", f"{device!r}", f"one of {list(PROFILE_DEVICES)}")
    if "space" not in data:
        raise ProfileError.of(file, "space", "missing", f"one of {list(SPACES)}")
    space_name = data["space"]
    if space_name not in SPACES:
        raise ProfileError.of(file, "space", f"{space_name!r}", f"one of {list(SPACES)}")
    space = SPACES[space_name]

    deadman = load_section(DeadmanConfig, data.get("deadman", {}), source=file, section="deadman")
    stop = data.get("stop", {})
    stop_config = load_section(StopConfig, stop, source=file, section="stop")
    stop_button = stop_config.button if "button" in stop else None
    if stop_button is not None and deadman.required and stop_button == deadman.button:
        raise ProfileError.of(file, "stop.button", f"{stop_button} is the deadman button", "another button")

    names = SIGNAL_NAMES[space]
    tables = data.get("signals")
    if not isinstance(tables, dict):
        raise ProfileError.of(file, "signals", "missing or not a table",
                              f"one table per signal: {list(names)}")
    tables = _current_signal_names(file, tables)
    _unknown(file, "signals.", tables, names)
    signals = []
    for sig_name in names:
        where = f"signals.{sig_name}"
        if sig_name not in tables:
            raise ProfileError.of(file, where, "missing", f"every signal of space {space_name!r}: {list(names)}")
        t = tables[sig_name]
        if not isinstance(t, dict):
            raise ProfileError.of(file, where, "not a table", "a table with keys source, "
                                  + ", ".join(f.name for f in fields(SignalConfig) if f.name not in ("name", "source")))
        if "source" not in t:
            raise ProfileError.of(file, f"{where}.source", "missing", ", ".join(SOURCE_FORMS))
        try:
            source = SignalSource.parse(_str(file, f"{where}.source", t["source"]))
        except ValueError:
            raise ProfileError.of(file, f"{where}.source", f"{t['source']!r}", ", ".join(SOURCE_FORMS)) from None
        conditioning = {key: value for key, value in t.items() if key != "source"}
        signals.append(load_section(SignalConfig, conditioning, source=file, section=where,
                                    base=SignalConfig(sig_name, source)))
    return Profile(name, description, device, space, deadman, tuple(signals), file, stop_button)


def load_profile(name_or_file: str | Path) -> Profile:
    """Load and validate a shipped profile by NAME, or a profile FILE."""
    path = resolve_profile_path(str(name_or_file))
    file = str(path)
    if not path.exists():
        raise ProfileError.of(file, "--profile", "file not found",
                              f"an existing .toml file or one of {available_profiles()}")
    try:
        data = read_toml(path)
    except ConfigError as exc:  # unreadable, or not TOML: named as every config file is
        raise ProfileError(str(exc)) from None
    return parse_profile(data, file=file, default_name=path.stem)
