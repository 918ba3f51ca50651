"""What the daemon tells the teleop side each tick: the robot state, and the ground truth beside it."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from robot_side.link import wire
from robot_side.link.intake import IntakeReading
from robot_side.link.transport import Keys
from robot_side.link.truth_wire import encode_truth, truth_key

if TYPE_CHECKING:
    from robot_side.safety.emergency_stop import StopState


class StateBroadcast:
    """``wire.RobotState`` on the state key every tick; with :meth:`declare_truth`, the ground truth too."""

    def __init__(self, session: Any, keys: Keys) -> None:
        self._keys = keys
        self._session = session
        self._state_pub = session.declare_publisher(keys.state)
        self._truth_pub: Any = None

    @property
    def with_truth(self) -> bool:
        """Whether the ground truth is broadcast (:meth:`declare_truth` was called)."""
        return self._truth_pub is not None

    def declare_truth(self) -> Callable[[], None]:
        """Broadcast the ground truth beside the state (what a person chasing the robot sees, for
        scripted teachers in other processes); returns what undeclares it."""
        self._truth_pub = self._session.declare_publisher(truth_key(self._keys.state))
        return self._truth_pub.undeclare

    def close(self) -> None:
        """Undeclare the state's publisher."""
        self._state_pub.undeclare()

    def publish_state(self, k: int, phase: int, smoothed: np.ndarray, action: np.ndarray,
                      intervening: bool, fallen: bool, reading: IntakeReading, stop: StopState, *,
                      approaching: bool = False) -> None:
        """Tick ``k``'s state: walk phase, smoothed sensors, the applied correction, the lease and the stop."""
        # Smoothed sensors are finite (faulty frames never reach the smoother) but for ticks
        # before the first valid frame; the wire carries no NaN, so those say 0.
        sensors = np.nan_to_num(np.clip(smoothed, -wire.MAX_STATE_ABS, wire.MAX_STATE_ABS), nan=0.0)
        state = wire.RobotState(
            sequence=k, t_send_mono_ns=time.monotonic_ns(), tick=k, walk_phase=phase, resolution=0,
            action_code=0, intervening=intervening, fallen=fallen,
            sensors=tuple(float(v) for v in sensors),
            action=tuple(float(v) for v in action),
            holder_id=reading.lease_holder, stopped=stop.stopped, stopped_by=stop.stopped_by,
            # A latched stop is what every sender needs to hear first.
            senders=tuple(wire.SenderStatus(e.sender_id, "stopped" if stop.stopped else e.status)
                          for e in reading.senders),
            # Why nothing applies, when it is not the teacher's doing.
            waiting_estop=stop.waiting, approaching=approaching,
        )
        self._state_pub.put(wire.encode_state(state))

    def publish_truth(self, k: int, truth: Any) -> None:
        """Tick ``k``'s ground truth: to teachers (and the log) only; nothing on the robot side reads it back."""
        self._truth_pub.put(encode_truth(k, time.monotonic_ns(), truth))
