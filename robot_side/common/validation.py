"""One validation pattern for every config dataclass: ranges in the field, checked on load.

A config is a frozen dataclass whose bounded fields say their range where they are declared::

    @dataclass(frozen=True)
    class TrialConfig:
        time_limit_s: float = ranged(200.0, 0.0, None, "simulated s", low_open=True)

        def __post_init__(self) -> None:
            check_fields(self)

A field with a fixed set of values says them with :func:`one_of`; a constraint between fields
is one more ``ConfigError`` raised in ``__post_init__`` after ``check_fields``.

- :func:`load_section` builds one from a TOML table: an unknown key, a value of the wrong
  type, or one out of range is one :class:`ConfigError` naming the file, ``[section] key`` and
  what is allowed (``robot_side.config`` loads the daemon's sections the same way, teleop's
  profiles their tables).
- :func:`read_toml` is the one reader of a TOML file (a missing file or bad TOML is a
  ``ConfigError`` naming it); :func:`load_toml_section` is both together.
- :func:`check_fields` (from ``__post_init__``) checks a config built in code the same way,
  naming the class instead of a file.

The defaults are the dataclasses' own; a shipped TOML file only documents them.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any


class ConfigError(ValueError):
    """A configuration that cannot be used; the message names the file, key and allowed values."""


def ranged(default: Any, lo: float | None, hi: float | None, help_text: str, *, low_open: bool = False,
           optional: bool = False) -> Any:
    """A dataclass field allowed in ``lo .. hi`` (None: unbounded; ``low_open``: lo itself is not
    allowed; ``optional``: None is allowed too), with ``help_text`` (its unit) for the error."""
    return dataclasses.field(default=default, metadata={"range": (lo, hi), "help": help_text,
                                                        "low_open": low_open, "optional": optional})


def one_of(default: Any, choices: tuple[Any, ...]) -> Any:
    """A dataclass field whose value is one of ``choices`` (the error lists them)."""
    return dataclasses.field(default=default, metadata={"choices": tuple(choices)})


def allowed_range(f: dataclasses.Field) -> str:
    lo, hi = f.metadata["range"]
    low = "-inf" if lo is None else f"{lo} (excluded)" if f.metadata.get("low_open") else f"{lo}"
    return f"{low} .. {'inf' if hi is None else hi}"


def check_value(where: str, f: dataclasses.Field, value: Any) -> None:
    """ConfigError naming ``where`` when ``value`` is outside ``f``'s range or choices."""
    if value is None and f.metadata.get("optional"):
        return
    if "range" in f.metadata:
        lo, hi = f.metadata["range"]
        below = lo is not None and (value <= lo if f.metadata.get("low_open") else value < lo)
        if below or (hi is not None and value > hi) or (isinstance(value, float) and not math.isfinite(value)):
            raise ConfigError(f"{where} = {value!r}: allowed range is {allowed_range(f)} "
                              f"({f.metadata.get('help', '')})")
    choices = f.metadata.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(f"{where} = {value!r}: allowed values are {', '.join(map(str, choices))}")


def check_fields(obj: Any, *, owner: str | None = None) -> None:
    """Check every ranged field of the dataclass ``obj`` (call it from ``__post_init__``).

    Errors name ``owner: key`` (default: the class's name); ``owner=""`` names the key alone, for
    the keyword options of a class whose caller names where they came from.
    """
    prefix = f"{type(obj).__name__ if owner is None else owner}: " if owner != "" else ""
    for f in dataclasses.fields(obj):
        check_value(f"{prefix}{f.name}", f, getattr(obj, f.name))


def convert_value(where: str, f: dataclasses.Field, value: Any) -> Any:
    """A TOML value as the field's type (by its default), checked; ConfigError naming ``where``."""
    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
    if value is None or (default is None and not f.metadata.get("optional")):
        raise ConfigError(f"{where} = {value!r}: not a value this key takes")
    if default is None:  # optional number (None = derived): any number
        default = 0.0
    if isinstance(default, Mapping):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where} must be a table, got {value!r}")
        return MappingProxyType(dict(value))
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{where} = {value!r}: must be true or false")
    elif isinstance(default, tuple):
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"{where} = {value!r}: must be a list of strings")
        value = tuple(value)
    elif isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} = {value!r}: must be an integer")
    elif isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} = {value!r}: must be a number")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{where} = {value!r}: must be finite")
    elif isinstance(default, str):
        # A key whose default is "" may stay empty (an optional path); others may not.
        if not isinstance(value, str) or (not value and default != ""):
            raise ConfigError(f"{where} = {value!r}: must be a non-empty string")
    check_value(where, f, value)
    return value


def load_section(cls: type, table: Any, *, source: str, section: str, base: Any = None,
                 renamed: Mapping[str, str] | None = None) -> Any:
    """``cls`` from a TOML table (over ``base``, default ``cls()``), every key checked.

    ``renamed`` maps a key's old name to today's: a file with the old one keeps loading (both at
    once is an error).
    """
    if not isinstance(table, Mapping):
        raise ConfigError(f"{source}: [{section}] must be a table, got {table!r}")
    renamed = renamed or {}
    for key in table:
        new = renamed.get(key)
        if new is not None and new in table:
            raise ConfigError(f"{source}: [{section}] {key} is the old name of {new}; set only {new}")
    table = {renamed.get(key, key): value for key, value in table.items()}
    # A file sets the fields with a default; the others (a name, a parsed source) come with ``base``.
    fields = {f.name: f for f in dataclasses.fields(cls)
              if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING}
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ConfigError(f"{source}: [{section}] unknown key {unknown[0]!r}; allowed keys: {', '.join(fields)}")
    changes = {name: convert_value(f"{source}: [{section}] {name}", fields[name], value)
               for name, value in table.items()}
    return dataclasses.replace(cls() if base is None else base, **changes)


def read_toml(path: str | Path) -> dict[str, Any]:
    """The parsed TOML file ``path``; ConfigError naming it when it cannot be read or parsed."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config ({exc.strerror or exc})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from exc


def load_toml_section(cls: type, path: str | Path, section: str) -> Any:
    """``cls`` from ``[section]`` of the TOML file ``path`` (the defaults where the file has none)."""
    return load_section(cls, read_toml(path).get(section, {}), source=str(path), section=section)
