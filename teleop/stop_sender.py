"""Sending an emergency STOP and E-stop check-ins (robot_side.safety.emergency_stop), for ``mrmc stop``,
``mrmc estop`` and the teacher console."""

from __future__ import annotations

import secrets
import time
from typing import Any

from robot_side.link.transport import Keys
from robot_side.link.wire import (
    EstopCheckin,
    StopCause,
    StopMessage,
    WireError,
    decode_state,
    encode_checkin,
    encode_stop,
)

# A STOP is sent this many times (the daemon latches on the first; the copies cover a link
# that drops one while it reconnects).
STOP_COPIES = 3


class StopSender:
    """STOP and check-in publishers on one open session; ``stopped_state`` watches the robot
    confirm it."""

    def __init__(self, session: Any, keys: Keys, *, sender_id: int | None = None, watch_state: bool = True) -> None:
        import zenoh

        self.keys = keys
        self.sender_id = secrets.randbits(32) if sender_id is None else sender_id & 0xFFFFFFFF
        self._stop_pub = session.declare_publisher(keys.stop, congestion_control=zenoh.CongestionControl.BLOCK,
                                                   priority=zenoh.Priority.REAL_TIME, express=True)
        self._checkin_pub = session.declare_publisher(keys.estop, express=True)
        self._state_sub = (session.declare_subscriber(keys.state, zenoh.handlers.RingChannel(4))
                           if watch_state else None)
        self.stops_sent = 0
        self.checkins_sent = 0
        self.last_state = None

    def stop(self, cause: StopCause = StopCause.OPERATOR) -> None:
        for _ in range(STOP_COPIES):
            self._stop_pub.put(encode_stop(StopMessage(self.stops_sent, time.monotonic_ns(), self.sender_id, cause)))
        self.stops_sent += 1

    def check_in(self) -> None:
        self._checkin_pub.put(encode_checkin(EstopCheckin(self.checkins_sent, time.monotonic_ns(), self.sender_id)))
        self.checkins_sent += 1

    def poll_state(self) -> Any:
        """The newest robot state, if one arrived since the last call (else the previous one)."""
        while self._state_sub is not None and (sample := self._state_sub.try_recv()) is not None:
            try:
                self.last_state = decode_state(sample.payload.to_bytes())
            except WireError:
                continue
        return self.last_state

    def close(self) -> None:
        for entity in (self._stop_pub, self._checkin_pub, self._state_sub):
            if entity is not None:
                entity.undeclare()
