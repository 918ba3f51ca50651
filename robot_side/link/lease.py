"""One controller at a time: the control lease.

Two teachers streaming at once would otherwise take turns by arrival (the newest sample of
either wins), so the applied correction would flip between them from tick to tick and their
demonstrations would mix in the log. The lease gives the robot one teacher at a time:

- The first fresh sample with the deadman held (any fresh sample when the deadman is not
  required) takes the lease for its sender.
- While a lease is held only the holder's samples (and commands) are admitted; everyone
  else's are refused with reason ``not_lease_holder``, counted and logged, never applied.
- The lease ends when the holder's stream is stale past the staleness timeout, or when the
  holder has let go of the deadman for longer than ``release_grace_ms``; the next sample that
  qualifies takes it.

Time is the robot's monotonic receipt time of each sample (the intake's estimate), and
expiry is checked at each sample's receipt time before the sample is judged, so a second
teacher takes over on the first of its samples received after the first teacher's stream
went stale: within the staleness timeout plus one tick.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class LeaseEvent:
    """A change of holder: ``holder`` None means the lease was released (``cause`` says why:
    "taken", "stale", "released"; "restarted": the holder started again, and keeps it)."""

    t_mono_ns: int
    holder: int | None
    cause: str
    previous: int | None


class ControlLease:
    """The lease state; feed it each valid sample in arrival order with :meth:`admit`."""

    def __init__(self, *, staleness_timeout_ms: float, release_grace_ms: float, require_deadman: bool = True) -> None:
        if staleness_timeout_ms <= 0 or release_grace_ms < 0:
            raise ValueError("staleness_timeout_ms must be > 0 and release_grace_ms >= 0")
        self.staleness_timeout_ns = int(staleness_timeout_ms * 1e6)
        self.release_grace_ns = int(release_grace_ms * 1e6)
        self.require_deadman = bool(require_deadman)
        self.holder: int | None = None
        self._last_ns = 0
        self._released_since_ns: int | None = None
        self.events: list[LeaseEvent] = []
        self.grants = 0
        self.refused = 0

    def expire(self, now_ns: int) -> None:
        """End the lease if the holder's stream went stale or its deadman stayed released."""
        if self.holder is None:
            return
        if now_ns - self._last_ns > self.staleness_timeout_ns:
            self._end(now_ns, "stale")
        elif self._released_since_ns is not None and now_ns - self._released_since_ns > self.release_grace_ns:
            self._end(now_ns, "released")

    def _end(self, now_ns: int, cause: str) -> None:
        self.events.append(LeaseEvent(now_ns, None, cause, self.holder))
        self.holder = None
        self._released_since_ns = None

    def admit(self, sender_id: int, deadman: bool, t_recv_ns: int) -> bool:
        """Whether this sample may be applied; updates the lease. False: ``not_lease_holder``."""
        self.expire(t_recv_ns)
        if self.holder is None:
            if deadman or not self.require_deadman:
                self.holder = sender_id
                self.grants += 1
                self.events.append(LeaseEvent(t_recv_ns, sender_id, "taken", None))
            else:
                # Nobody holds the robot and this sample does not ask to: it may be the newest
                # (it is not intervening), it takes nothing.
                return True
        if sender_id != self.holder:
            self.refused += 1
            return False
        self._last_ns = max(self._last_ns, t_recv_ns)
        if deadman or not self.require_deadman:
            self._released_since_ns = None
        elif self._released_since_ns is None:
            self._released_since_ns = t_recv_ns
        return True

    def follow_restart(self, sender_id: int, t_recv_ns: int) -> None:
        """The sender started again (``robot_side.link.intake``): if it held the lease it keeps it,
        as a fresh holder (its release grace, if its previous run had let go, is forgotten)."""
        if self.holder != sender_id:
            return
        self._last_ns = max(self._last_ns, t_recv_ns)
        self._released_since_ns = None
        self.events.append(LeaseEvent(t_recv_ns, sender_id, "restarted", sender_id))

    def take_events(self) -> list[LeaseEvent]:
        """The holder changes since the last call (for the log)."""
        out, self.events = self.events, []
        return out


class LeaseLog:
    """A run's changes of holder, each with the tick it was seen at and said once."""

    def __init__(self) -> None:
        self.events: list[dict[str, Any]] = []

    def note(self, events: Iterable[LeaseEvent], tick: int) -> None:
        for ev in events:
            record = {"tick": tick, "t_mono_ns": ev.t_mono_ns, "holder": ev.holder,
                      "previous": ev.previous, "cause": ev.cause}
            self.events.append(record)
            if ev.cause == "restarted":
                log.info("tick %d: sender %08x started again and keeps the control lease", tick, ev.holder)
            elif ev.holder is not None:
                log.info("tick %d: sender %08x takes the control lease", tick, ev.holder)
            else:
                log.info("tick %d: sender %08x's lease ended (%s)", tick, ev.previous, ev.cause)

    def summary(self, lease: ControlLease) -> dict[str, Any]:
        """The run's lease: grants, refused samples, the holder now and every change of holder."""
        return {"grants": lease.grants, "refused_samples": lease.refused, "holder": lease.holder,
                "events": list(self.events)}
