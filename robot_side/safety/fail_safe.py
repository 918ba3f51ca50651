"""How a daemon run comes down: its failure said once, then the safe posture, or nothing at all.

Every failure (``robot_side.safety.failure``) ends in the safe posture first
(``robot_side.safety.safe_posture``); release follows when the daemon is left. A robot that must
not be commanded again (rested by something else while the loop stood still, or never driven)
is left as it is. An emergency stop on an endpoint with its own rest (NAOqi ``rest()``: crouch,
stiffness off) rests it once, and nothing is commanded after that.
"""

from __future__ import annotations

import logging
import traceback
from typing import Any

import numpy as np

from robot_side.endpoints.protocol import EndpointError, EndpointStalled, RestWatch
from robot_side.safety.failure import Failure, StopDriving
from robot_side.safety.limits import CommandLimiter, safe_posture
from robot_side.safety.resume_check import ResumeCheck
from robot_side.safety.safe_posture import RestingEndpoint, SafePostureResult, enter_safe_posture
from robot_side.safety.sensor_faults import SensorFaultError

log = logging.getLogger(__name__)


class FailSafe:
    """A run's failure (None: a full run), and what its end did to the robot."""

    def __init__(self, limiter: CommandLimiter, resume: ResumeCheck, *, period_s: float) -> None:
        self._limiter = limiter
        self._resume = resume
        self._period_s = period_s
        # The crouch safety holds after a fall and during an emergency stop.
        self.posture = safe_posture()
        self.failure: Failure | None = None
        self.endpoint_error: str | None = None  # why the endpoint was lost, if it was
        self.safe_posture_result: SafePostureResult | None = None
        # Set when the run ended without the daemon's safe posture (StopDriving).
        self._left_as_is = False
        self._rested_for_stop = False

    def stop(self, kind: str, detail: str, tick: int, *, left_as_is: bool = False) -> None:
        """End the run for ``kind``; ``left_as_is``: command nothing more, not even the safe posture."""
        self.failure = Failure(kind, detail, tick)
        if left_as_is:
            self._left_as_is = True
        log.error("%s; stopping, commanding nothing more" if left_as_is else "%s; stopping", detail)

    def tick_failed(self, exc: Exception, tick: int) -> None:
        """End the run for what a tick raised, reported once."""
        if isinstance(exc, StopDriving):
            self.stop(exc.kind, exc.detail, tick, left_as_is=True)
        elif isinstance(exc, EndpointError):
            # The robot went away: stop, keep what was logged, report it in the summary.
            log.error("endpoint lost at tick %d: %s; stopping", tick, exc)
            self.endpoint_error = str(exc)
            kind = "stalled" if isinstance(exc, EndpointStalled) else "endpoint_lost"
            self.failure = Failure(kind, str(exc), tick)
        elif isinstance(exc, SensorFaultError):
            log.error("sensor fault: %s; stopping", exc)
            self.failure = Failure("sensor_fault", str(exc), tick)
        else:
            log.error("error in tick %d: %s", tick, "".join(traceback.format_exception(exc)).rstrip())
            self.failure = Failure("tick_error", f"{type(exc).__name__}: {exc}", tick)

    def fall_ends_run(self, fell_at_tick: int, previous_command: np.ndarray | None, tick: int) -> bool:
        """After a fall the crouch is held until reached, at most 3 s, before the run ends ("fallen")."""
        crouch_held = previous_command is not None and bool(np.max(np.abs(previous_command - self.posture)) < 1e-3)
        if not crouch_held and tick - fell_at_tick <= int(round(3.0 / self._period_s)):
            return False
        self.stop("fallen", f"the robot fell at tick {fell_at_tick}", tick)
        return True

    def rest_for_stop(self, ep: RestingEndpoint, previous_command: np.ndarray | None) -> None:
        """Rest the robot once for an emergency stop (NAOqi's rest() blocks the loop a second
        or more: one overrun; the guard is stopped first, its watch being over)."""
        if self._rested_for_stop:
            return
        self._rested_for_stop = True
        # The robot is rested on purpose and stays so: the guard's watch is over (rest() also
        # blocks the loop longer than its heartbeat timeout).
        self._resume.end_watch()
        result = enter_safe_posture(ep, previous_command=previous_command, limiter=self._limiter,
                                    period_s=self._period_s)
        if result.reached:
            log.error("emergency stop: the endpoint rested (its own rest(): crouch, stiffness off)")
        else:
            log.error("emergency stop: the endpoint's rest() failed: %s", result.error)

    def come_down(self, endpoint: Any, previous_command: np.ndarray | None) -> None:
        """The failure path's first step: the safe posture (release follows in ``__exit__``)."""
        self._resume.stop_guard()  # the daemon rests the robot itself now; its quiet is not a death
        if self._left_as_is:
            # Rested by another, or never driven: nothing is commanded, and leaving the endpoint
            # releases nothing a guard may still be doing.
            if isinstance(endpoint, RestWatch) and self.failure is not None and self.failure.kind == "stalled":
                endpoint.leave_as_rested()
            self.safe_posture_result = SafePostureResult("none", False, 0, "left as it is: " + (
                self.failure.detail if self.failure else ""))
            log.warning("failure %s: nothing commanded", self.failure.kind if self.failure else "?")
            return
        self.safe_posture_result = enter_safe_posture(
            endpoint, previous_command=previous_command, limiter=self._limiter, period_s=self._period_s)
        log.warning("failure %s: safe posture %s", self.failure.kind if self.failure else "?",
                    self.safe_posture_result.to_json())
