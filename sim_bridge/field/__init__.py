"""The soccer-field world for the task domains (thesis appendix A, chapters 5-7).

Modules: ``world`` (FieldWorld), composing ``geometry`` (goals, walls, obstacles), ``perception``
(the visual sonar, the ball's sighting), ``motion`` (the holonomic robot) and ``ball`` (kicks, rolling);
``uncertainty_levels`` (7.3), ``render`` (top-down PNG); the named field setups are the robot
side's (``robot_side.tasks.field_setups``). The main names are re-exported lazily, so
importing the package does not load PyBullet or matplotlib.
"""

from __future__ import annotations

from typing import Any

from robot_side.common.lazy import resolve

_EXPORTS = {
    "FieldWorld": "sim_bridge.field.world",
    "MotionResult": "sim_bridge.field.motion",
    "KickResult": "sim_bridge.field.ball",
    "UncertaintyLevel": "sim_bridge.field.uncertainty_levels",
    "UNCERTAINTY_LEVELS": "sim_bridge.field.uncertainty_levels",
    "render_field": "sim_bridge.field.render",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'sim_bridge.field' has no attribute {name!r}") from None
    return resolve(f"{module}:{name}", what="sim_bridge.field export")
