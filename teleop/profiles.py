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

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robot_side.link.vocabulary import current_signal_name
from robot_side.link.wire import MAX_CORRECTION_ABS, CorrectionSpace
from teleop.conditioning import (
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
_STOP_KEYS = ("button",)
_DEADMAN_KEYS = ("required", "button")
_SIGNAL_KEYS = ("source", "scale", "offset", "deadzone", "invert", "clamp", "lowpass_hz")
MAX_SCALE_ABS = 100.0
MAX_DEADZONE = 1.0
MAX_LOWPASS_HZ = 500.0  # Nyquist of the 1 kHz stream


class ProfileError(ValueError):
    """A profile that cannot be used; the message names the file, the key and what is allowed."""

    def __init__(self, file: str, key: str, problem: str, allowed: str) -> None:
        super().__init__(f"{file}: {key}: {problem}; allowed: {allowed}")
        self.file, self.key, self.allowed = file, key, allowed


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
        raise ProfileError(
            name_or_file, "--profile", "no such shipped profile or file",
            f"a .toml file or one of {available_profiles()}")
    return shipped


def _unknown(file: str, where: str, table: dict[str, Any], allowed: tuple[str, ...]) -> None:
    for key in table:
        if key not in allowed:
            raise ProfileError(file, f"{where}{key}", "unknown key", f"{list(allowed)}")


def _current_signal_names(file: str, tables: dict[str, Any]) -> dict[str, Any]:
    """The signal tables under today's names: an old name (``x_left``, robot_side.link.vocabulary's
    OLD_SIGNAL_NAMES) reads as its current one (``C_x_left``); both in one file is an error."""
    out: dict[str, Any] = {}
    written_as: dict[str, str] = {}
    for key, table in tables.items():
        name = current_signal_name(key)
        if name in out:
            raise ProfileError(file, f"signals.{key}", f"names the same signal as signals.{written_as[name]}",
                               "one table per signal")
        out[name], written_as[name] = table, key
    return out


def _number(file: str, key: str, value: Any, lo: float, hi: float, *, lo_open: bool = False) -> float:
    rng = f"{'(' if lo_open else '['}{lo}, {hi}]"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ProfileError(file, key, f"{value!r} is not a number", f"a number in {rng}")
    v = float(value)
    if not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo):
        raise ProfileError(file, key, f"{value!r} is out of range", f"a number in {rng}")
    return v


def _bool(file: str, key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ProfileError(file, key, f"{value!r} is not a boolean", "true or false")
    return value


def _int(file: str, key: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ProfileError(file, key, f"{value!r}", f"an integer in [{lo}, {hi}]")
    return value


def _str(file: str, key: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ProfileError(file, key, f"{value!r} is not a string", "a string")
    return value


def parse_profile(data: dict[str, Any], *, file: str, default_name: str) -> Profile:
    """Validate a parsed TOML document into a Profile (``file`` is named in errors)."""
    _unknown(file, "", data, _TOP_KEYS)
    name = _str(file, "name", data.get("name", default_name))
    description = _str(file, "description", data.get("description", ""))
    device = _str(file, "device", data.get("device", "any"))
    if device not in PROFILE_DEVICES:
        raise ProfileError(file, "device", f"{device!r}", f"one of {list(PROFILE_DEVICES)}")
    if "space" not in data:
        raise ProfileError(file, "space", "missing", f"one of {list(SPACES)}")
    space_name = data["space"]
    if space_name not in SPACES:
        raise ProfileError(file, "space", f"{space_name!r}", f"one of {list(SPACES)}")
    space = SPACES[space_name]

    dm = data.get("deadman", {})
    if not isinstance(dm, dict):
        raise ProfileError(file, "deadman", "not a table", f"a table with keys {list(_DEADMAN_KEYS)}")
    _unknown(file, "deadman.", dm, _DEADMAN_KEYS)
    deadman = DeadmanConfig(
        required=_bool(file, "deadman.required", dm.get("required", True)),
        button=_int(file, "deadman.button", dm.get("button", 0), 0, 31),
    )

    stop = data.get("stop", {})
    if not isinstance(stop, dict):
        raise ProfileError(file, "stop", "not a table", f"a table with keys {list(_STOP_KEYS)}")
    _unknown(file, "stop.", stop, _STOP_KEYS)
    stop_button = _int(file, "stop.button", stop["button"], 0, 31) if "button" in stop else None
    if stop_button is not None and deadman.required and stop_button == deadman.button:
        raise ProfileError(file, "stop.button", f"{stop_button} is the deadman button", "another button")

    names = SIGNAL_NAMES[space]
    tables = data.get("signals")
    if not isinstance(tables, dict):
        raise ProfileError(file, "signals", "missing or not a table",
                           f"one table per signal: {list(names)}")
    tables = _current_signal_names(file, tables)
    _unknown(file, "signals.", tables, names)
    signals = []
    for sig_name in names:
        where = f"signals.{sig_name}"
        if sig_name not in tables:
            raise ProfileError(file, where, "missing", f"every signal of space {space_name!r}: {list(names)}")
        t = tables[sig_name]
        if not isinstance(t, dict):
            raise ProfileError(file, where, "not a table", f"a table with keys {list(_SIGNAL_KEYS)}")
        _unknown(file, f"{where}.", t, _SIGNAL_KEYS)
        if "source" not in t:
            raise ProfileError(file, f"{where}.source", "missing", ", ".join(SOURCE_FORMS))
        try:
            source = SignalSource.parse(_str(file, f"{where}.source", t["source"]))
        except ValueError:
            raise ProfileError(file, f"{where}.source", f"{t['source']!r}", ", ".join(SOURCE_FORMS)) from None
        signals.append(SignalConfig(
            name=sig_name,
            source=source,
            scale=_number(file, f"{where}.scale", t.get("scale", 1.0), -MAX_SCALE_ABS, MAX_SCALE_ABS),
            offset=_number(file, f"{where}.offset", t.get("offset", 0.0), -MAX_CORRECTION_ABS, MAX_CORRECTION_ABS),
            deadzone=_number(file, f"{where}.deadzone", t.get("deadzone", 0.0), 0.0, MAX_DEADZONE),
            invert=_bool(file, f"{where}.invert", t.get("invert", False)),
            clamp=_number(file, f"{where}.clamp", t.get("clamp", MAX_CORRECTION_ABS), 0.0,
                          MAX_CORRECTION_ABS, lo_open=True),
            lowpass_hz=_number(file, f"{where}.lowpass_hz", t.get("lowpass_hz", 0.0), 0.0, MAX_LOWPASS_HZ),
        ))
    return Profile(name, description, device, space, deadman, tuple(signals), file, stop_button)


def load_profile(name_or_file: str | Path) -> Profile:
    """Load and validate a shipped profile by NAME, or a profile FILE."""
    path = resolve_profile_path(str(name_or_file))
    file = str(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ProfileError(file, "--profile", "file not found",
                           f"an existing .toml file or one of {available_profiles()}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(file, "(syntax)", f"not valid TOML ({exc})", "TOML 1.0") from None
    return parse_profile(data, file=file, default_name=path.stem)
