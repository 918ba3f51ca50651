"""The one resolver of lazy ``"module:Attr"`` tables.

Implementations (endpoints, devices, policies, similarities, worlds) are chosen from
explicit tables of ``"module:Attr"`` strings and imported only when chosen, never by import
side effects (DESIGN.md). A table entry is a string, not an import: naming
``"sim_bridge.field.world:FieldWorld"`` in ``robot_side`` keeps the layering
(tests/test_layering.py) because nothing is imported until a run asks for it.

The module has no dependencies, so every package (teleop included) may use it.
"""

from __future__ import annotations

import importlib
from typing import Any


class ResolveError(ValueError):
    """A table entry that is not ``"module:Attr"`` or names nothing in its module."""


def resolve(spec: str, *, what: str = "entry") -> Any:
    """Import ``module`` and return its ``Attr`` for ``spec = "module:Attr"``.

    ImportError from the module itself (e.g. a missing optional dependency) propagates as it
    is, so its message names what is missing; a malformed spec or a missing attribute is a
    :class:`ResolveError` naming ``what`` and the spec.
    """
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise ResolveError(f"{what} {spec!r} is not 'module:Attr'")
    module = importlib.import_module(module_name)
    try:
        return getattr(module, attr)
    except AttributeError:
        raise ResolveError(f"{what} {spec!r}: module {module_name} has no {attr!r}") from None
