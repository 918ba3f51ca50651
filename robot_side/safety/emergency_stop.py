"""The emergency stop: a STOP from any authenticated peer, and the optional E-stop heartbeat.

- A STOP (wire kind STOP on ``<prefix>/<robot>/safety/stop``) is accepted from any sender
  that reaches the daemon: not only the lease holder (in a secured deployment the access
  policy admits every certificate ``mrmc keys init`` issued on ``safety/**``). On the first
  tick after its receipt the daemon commands the safe posture, and it latches: nothing is
  applied again (no correction, no advice, no policy) until the daemon is restarted.
- Heartbeat mode (``[safety] estop_heartbeat_ms`` > 0, the Spot SDK's E-Stop model): an E-stop
  endpoint (``mrmc estop``) checks in on ``<prefix>/<robot>/safety/estop``. Until the first
  check-in the robot holds its safe posture without latching (it waits for an endpoint);
  once one has checked in, no check-in for longer than the heartbeat latches a STOP with
  cause ``estop_heartbeat_lost``.

Messages come through bounded ``RingChannel`` s drained each tick, as the intake's do.
"""

from __future__ import annotations

import collections
import logging
import time
from dataclasses import dataclass, field
from typing import Any

from robot_side.link import wire
from robot_side.link.transport import Keys

log = logging.getLogger(__name__)

STOP_CAUSES = ("stop_command", "estop_heartbeat_lost")


@dataclass(frozen=True)
class StopState:
    """What the emergency stop says at one tick.

    Attributes:
        stopped: latched: the robot holds its safe posture until restarted.
        waiting: heartbeat mode, no E-stop endpoint has checked in yet (safe posture, not latched).
        cause: why it stopped (one of STOP_CAUSES), or None.
        stopped_by: the sender of the STOP (or the last E-stop endpoint seen), or None.
        stop_tick: the first tick that held the safe posture because of it, or None.
        stop_mono_ns: when the STOP was received (robot's monotonic clock), or None.
    """

    stopped: bool
    waiting: bool
    cause: str | None
    stopped_by: int | None
    stop_tick: int | None
    stop_mono_ns: int | None

    @property
    def holding(self) -> bool:
        """The safe posture is commanded this tick."""
        return self.stopped or self.waiting


@dataclass
class StopCounters:
    stops_received: int = 0
    checkins: int = 0
    rejected: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"stops_received": self.stops_received, "checkins": self.checkins, "rejected": dict(self.rejected)}


class EmergencyStop:
    """Latched STOP plus the optional heartbeat; see the module docstring."""

    def __init__(self, *, heartbeat_ms: float = 0.0, queue_capacity: int = 64) -> None:
        if heartbeat_ms < 0:
            raise ValueError("heartbeat_ms must be >= 0 (0: off)")
        self.heartbeat_ns = int(heartbeat_ms * 1e6)
        self.queue_capacity = int(queue_capacity)
        self._stop_q: collections.deque[bytes] = collections.deque(maxlen=queue_capacity)
        self._checkin_q: collections.deque[bytes] = collections.deque(maxlen=queue_capacity)
        self._subs: list[Any] = []
        self._stop_sub: Any = None
        self._checkin_sub: Any = None
        self.counters = StopCounters()
        self._stopped = False
        self._cause: str | None = None
        self._by: int | None = None
        self._tick: int | None = None
        self._t_ns: int | None = None
        self._last_checkin_ns: int | None = None
        self._last_checkin_sender: int | None = None
        self._prev_poll_ns: int | None = None

    def subscribe(self, session: Any, keys: Keys) -> EmergencyStop:
        import zenoh

        self._stop_sub = session.declare_subscriber(keys.stop, zenoh.handlers.RingChannel(self.queue_capacity))
        self._checkin_sub = session.declare_subscriber(keys.estop, zenoh.handlers.RingChannel(self.queue_capacity))
        self._subs = [self._stop_sub, self._checkin_sub]
        return self

    def close(self) -> None:
        for sub in self._subs:
            try:
                sub.undeclare()
            except Exception as exc:  # noqa: BLE001 - a closed session already undeclared it
                log.debug("undeclaring an emergency-stop subscriber: %s", exc)
        self._subs = []
        self._stop_sub = self._checkin_sub = None

    def feed_stop(self, payload: bytes) -> None:
        self._stop_q.append(payload)

    def feed_checkin(self, payload: bytes) -> None:
        self._checkin_q.append(payload)

    @staticmethod
    def _drain(queue: collections.deque[bytes], sub: Any) -> list[bytes]:
        out = list(queue)
        queue.clear()
        if sub is not None:
            while (sample := sub.try_recv()) is not None:
                out.append(sample.payload.to_bytes())
        return out

    def _reject(self, reason: str) -> None:
        self.counters.rejected[reason] = self.counters.rejected.get(reason, 0) + 1

    def _latch(self, cause: str, sender: int | None, tick: int, now_ns: int) -> None:
        self._stopped, self._cause, self._by, self._tick, self._t_ns = True, cause, sender, tick, now_ns
        log.error("EMERGENCY STOP at tick %d: %s%s; holding the safe posture until restarted", tick, cause,
                  "" if sender is None else f" (sender {sender:08x})")

    def poll(self, tick: int, now_ns: int | None = None) -> StopState:
        """Drain STOPs and check-ins that arrived since the last tick; latch if one says so."""
        now = time.monotonic_ns() if now_ns is None else now_ns
        for payload in self._drain(self._checkin_q, self._checkin_sub):
            try:
                msg = wire.decode_checkin(payload)
            except wire.WireError as exc:
                self._reject(exc.reason)
                continue
            self.counters.checkins += 1
            # It arrived after the previous poll: dating it then errs towards stopping sooner,
            # so the robot stops within the heartbeat plus one tick of the last check-in.
            self._last_checkin_ns = now if self._prev_poll_ns is None else self._prev_poll_ns
            self._last_checkin_sender = msg.sender_id
        for payload in self._drain(self._stop_q, self._stop_sub):
            try:
                msg = wire.decode_stop(payload)
            except wire.WireError as exc:
                self._reject(exc.reason)
                continue
            self.counters.stops_received += 1
            if not self._stopped:
                self._latch("stop_command", msg.sender_id, tick, now)
        self._prev_poll_ns = now
        waiting = False
        if self.heartbeat_ns and not self._stopped:
            if self._last_checkin_ns is None:
                waiting = True
            elif now - self._last_checkin_ns > self.heartbeat_ns:
                self._latch("estop_heartbeat_lost", self._last_checkin_sender, tick, now)
        return StopState(self._stopped, waiting, self._cause, self._by, self._tick, self._t_ns)
