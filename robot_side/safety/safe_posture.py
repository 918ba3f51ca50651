"""The safe posture: the one place every failure path, and a STOP, sends the robot.

An endpoint that knows its own way to rest (:class:`RestingEndpoint`, e.g. NAOqi's
``ALMotion.rest()``: crouch, then stiffness off) is asked to rest. Any other endpoint is
walked to the crouch of :func:`robot_side.safety.limits.safe_posture` through the same joint-limit
and joint-speed limiter as every command, one control period at a time (a simulator is
stepped, a real-time endpoint waits a period between commands), for at most ``max_s``.

The caller releases the endpoint afterwards (its ``__exit__``); this module never raises:
it reports what it did, or why it could not, as :class:`SafePostureResult`.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from robot_side.endpoints.protocol import SteppedEndpoint
from robot_side.safety.limits import CommandLimiter, safe_posture

log = logging.getLogger(__name__)

# Joints within this of the crouch count as there.
_ARRIVED_RAD = 1e-3


@runtime_checkable
class RestingEndpoint(Protocol):
    """An endpoint that can put the robot to rest its own way (crouch, then stiffness off)."""

    def rest(self) -> None: ...


@dataclass(frozen=True)
class SafePostureResult:
    """What :func:`enter_safe_posture` did.

    Attributes:
        how: "rest" (the endpoint's own rest), "crouch" (commanded to the crouch) or "none".
        reached: the crouch was reached (or rest() returned).
        ticks: crouch commands sent.
        error: why it could not be done, else None.
    """

    how: str
    reached: bool
    ticks: int = 0
    error: str | None = None

    def to_json(self) -> dict[str, object]:
        return {"how": self.how, "reached": self.reached, "ticks": self.ticks, "error": self.error}


def enter_safe_posture(
    endpoint: object,
    *,
    previous_command: np.ndarray | None,
    limiter: CommandLimiter,
    period_s: float,
    max_s: float = 3.0,
) -> SafePostureResult:
    """Bring the robot to its safe posture; see the module docstring."""
    try:
        if isinstance(endpoint, RestingEndpoint):
            endpoint.rest()
            return SafePostureResult("rest", True)
        goal = safe_posture()
        q = goal if previous_command is None else np.asarray(previous_command, dtype=float)
        stepped = isinstance(endpoint, SteppedEndpoint)
        ticks = 0
        for _ in range(max(1, int(round(max_s / period_s)))):
            q = limiter.limit(goal, q)
            endpoint.command_joints(q)  # type: ignore[attr-defined]
            ticks += 1
            if stepped:
                endpoint.step_tick()  # type: ignore[attr-defined]
            else:
                time.sleep(period_s)
            if np.max(np.abs(q - goal)) < _ARRIVED_RAD:
                return SafePostureResult("crouch", True, ticks)
        return SafePostureResult("crouch", False, ticks, f"crouch not reached within {max_s} s")
    except Exception as exc:  # noqa: BLE001 - a failure path must go on to release and report
        log.error("the safe posture could not be commanded: %s", exc)
        return SafePostureResult("none", False, 0, f"{type(exc).__name__}: {exc}")
