"""Never resume driving a robot something else rested: the daemon's guard, and the check after a stall.

A loop that stood still longer than the staleness timeout (SIGSTOP, a hung call) asks, before
it commands anything, whether the robot was rested meanwhile: with its own guard process
(``robot_side.safety.guard``), a gap past the guard's heartbeat timeout is answer enough;
otherwise an endpoint that can tell (``robot_side.endpoints.protocol.RestWatch``) is asked. If
so the run ends at once (exit code 7) and nothing more is commanded, not even the safe posture.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from robot_side.endpoints.protocol import RestWatch
from robot_side.safety.failure import StopDriving

if TYPE_CHECKING:
    from robot_side.config import DaemonConfig

log = logging.getLogger(__name__)


class ResumeCheck:
    """The daemon's side of the guard's watch, and the check before the first command after a stall."""

    def __init__(self, *, staleness_timeout_ms: float) -> None:
        # Set while a guard watches this daemon's heartbeat (robot_side.safety.guard): a loop that stood
        # still longer than this must not resume driving a robot the guard has rested.
        self.guard_timeout_ms: float | None = None
        self._guard: Any = None
        self._reconnects_seen = 0
        # A gap this long between two joint commands is a resume: the robot is asked first
        # whether something else rested it meanwhile (robot_side.endpoints.protocol.RestWatch).
        self._resume_after_ns = int(staleness_timeout_ms * 1e6)
        self._last_command_ns: int | None = None

    def start_guard(self, config: DaemonConfig, *, listen: list[str] | None,
                    endpoint_given: bool) -> Callable[[], None] | None:
        """For a NAOqi endpoint the config names (not one handed in): a guard process that rests
        the robot if this daemon stops; returns what stops it (None: no guard)."""
        from robot_side.endpoints.table import scheme_of

        if not config.guard.enabled or scheme_of(config.endpoint.url) not in ("naoqi", "naoqis") \
                or endpoint_given:
            return None
        from robot_side.safety.guard import start_guard_process

        self._guard = start_guard_process(config, listen=listen)
        self.guard_timeout_ms = config.guard.heartbeat_timeout_ms
        return self.stop_guard

    def guard_acted(self) -> bool:
        """Whether the guard process ended by itself: rc 0, it rested the robot; else it failed."""
        guard = self._guard
        if guard is None or guard.poll() is None:
            return False
        rc = guard.returncode
        self.end_watch()
        if rc == 0:
            return True
        log.error("the guard exited with %s: the robot is no longer guarded against a hung daemon", rc)
        return False

    def stop_guard(self) -> None:
        """Stop the guard process (it exits without acting), if one runs."""
        guard, self._guard = self._guard, None
        if guard is not None:
            from robot_side.safety.guard import stop_guard_process

            stop_guard_process(guard)

    def end_watch(self) -> None:
        """The guard's watch is over: stopped, and its timeout no longer a reason to stop."""
        self.stop_guard()
        self.guard_timeout_ms = None

    def before_command(self, endpoint: Any, tick: int) -> None:
        """Just before a joint command: raise StopDriving if, after a stall since the previous
        command was about to go out, the robot was rested meanwhile."""
        self._check(endpoint, tick)
        # Timed before the command: a stall inside it (or anywhere after it) is then a gap at
        # the next command, checked before that one goes out.
        self._last_command_ns = time.monotonic_ns()

    def _check(self, endpoint: Any, tick: int) -> None:
        if self._last_command_ns is None:
            return
        gap_ns = time.monotonic_ns() - self._last_command_ns
        if gap_ns <= self._resume_after_ns:
            return
        gap_ms = gap_ns / 1e6
        reconnects = int(getattr(endpoint, "reconnects", 0))
        reconnected, self._reconnects_seen = reconnects != self._reconnects_seen, reconnects
        # A gap the endpoint spent reconnecting is its own business (it re-entered and ramps up
        # from where the robot stands); any other stall this long means the guard has acted.
        if self.guard_timeout_ms is not None and gap_ms > self.guard_timeout_ms and not reconnected:
            raise StopDriving("stalled", f"the loop stood still {gap_ms:.0f} ms (> the guard's "
                                         f"{self.guard_timeout_ms:.0f} ms heartbeat timeout): the guard has rested "
                                         "the robot")
        if isinstance(endpoint, RestWatch):
            why = endpoint.rested_by_other()
            if why is not None:
                raise StopDriving("stalled", f"the loop stood still {gap_ms:.0f} ms and meanwhile {why}")
            log.warning("tick %d: resumed after %.0f ms; the robot is as this daemon left it", tick, gap_ms)
