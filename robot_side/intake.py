"""Newest-sample correction intake: never blocks the loop, times out stale streams.

Zenoh hands samples to a bounded ``RingChannel`` (Rust side: no Python callback, no GIL at
1 kHz; the oldest are dropped when full, which shows up as sequence gaps); each tick
:meth:`CorrectionIntake.poll` drains it with ``try_recv``, decodes, counts and chooses.

Receipt time, on the robot's monotonic clock, is what the staleness timeout and the log's
"teacher_time" timeline use. A sample drained now arrived after the previous drain and
before now; inside that interval its arrival is estimated per sender as
``t_send + offset``, where ``offset`` is the smallest ``t_drain - t_send`` seen from that
sender (its clock offset plus the shortest delivery), relaxed upward by 100 ppm so drift is
tracked. Only differences of one sender's own clock are used: its absolute value is never
compared with the robot's, so the sender may be another process or another machine.

One controller at a time: every valid sample also goes through the control lease
(:mod:`robot_side.lease`); a sample of a sender who does not hold it is refused with reason
``not_lease_holder`` (kept in the batch for the log, never the newest). What the intake last
did with each recent sender is in :attr:`IntakeReading.senders`, for the state broadcast.

"No correction" and "correction = 0" are different facts: :class:`IntakeReading` has
``values`` None when no fresh sample exists, and ``correction`` zeros whenever the teacher
is not intervening.
"""

from __future__ import annotations

import collections
import logging
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robot_side import wire
from robot_side.lease import ControlLease, LeaseEvent
from robot_side.transport import Keys

log = logging.getLogger(__name__)

# Rejections that are not wire errors: a well-formed sample the daemon cannot use.
EXTRA_REJECT_REASONS = ("space", "channels", "not_lease_holder")
# Senders whose latest status the intake remembers (the state broadcast reports the newest few).
_SENDER_TABLE_SIZE = 64
_HALF_SEQ = 1 << 31
_SEQ_MOD = 1 << 32
# A backward jump this large is a restarted sender, not a late packet.
_RESTART_JUMP = 10_000
# The receipt-time offset estimate rises by this fraction of elapsed time (tracks clock drift).
_OFFSET_RELAX = 1e-4
# An offset this much above the estimate is a sender clock reset, not a delay.
_OFFSET_RESET_NS = 1_000_000_000


@dataclass(frozen=True)
class IntakeCounters:
    """Totals since the intake started.

    Attributes:
        arrived: messages taken from the subscriber (before decoding).
        accepted: valid correction samples.
        rejected: rejected messages by reason (wire reasons plus "space", "channels").
        gaps: sequence numbers missing in the stream (summed over senders).
        gap_events: times a gap was seen.
        reordered: samples older than one already seen from the same sender (not applied).
        duplicates: samples with a sequence already seen.
        restarts: senders whose sequence restarted (large backward jump).
        commands_accepted / commands_rejected: teacher commands (task domains).
    """

    arrived: int = 0
    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    gaps: int = 0
    gap_events: int = 0
    reordered: int = 0
    duplicates: int = 0
    restarts: int = 0
    commands_accepted: int = 0
    commands_rejected: dict[str, int] = field(default_factory=dict)

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def as_dict(self) -> dict[str, Any]:
        return {
            "arrived": self.arrived, "accepted": self.accepted,
            "rejected": self.rejected_total, "rejected_by_reason": dict(self.rejected),
            "gaps": self.gaps, "gap_events": self.gap_events, "reordered": self.reordered,
            "duplicates": self.duplicates, "restarts": self.restarts,
            "commands_accepted": self.commands_accepted,
            "commands_rejected": sum(self.commands_rejected.values()),
        }


@dataclass(frozen=True)
class TeacherBatch:
    """The valid samples received since the previous tick, in arrival order (for the log).

    Attributes:
        t_recv_mono_ns: (n,) receipt time on the robot's monotonic clock.
        t_send_mono_ns: (n,) sender's monotonic time (its own clock; not comparable).
        sequence: (n,) sequence numbers.
        sender_id: (n,) sender ids.
        deadman: (n,) deadman held.
        values: (n, C) channel values as received.
        admitted: (n,) the control lease admitted it (False: ``not_lease_holder``).
    """

    t_recv_mono_ns: np.ndarray
    t_send_mono_ns: np.ndarray
    sequence: np.ndarray
    sender_id: np.ndarray
    deadman: np.ndarray
    values: np.ndarray
    admitted: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.t_recv_mono_ns.shape[0])


@dataclass(frozen=True)
class IntakeReading:
    """What the intake says at one tick.

    Attributes:
        t_mono_ns: when the reading was taken (robot's monotonic clock).
        received: at least one valid sample arrived since the previous tick.
        fresh: the newest valid sample is younger than the staleness timeout.
        deadman: the newest fresh sample has the deadman held (False when not fresh).
        intervening: the teacher is correcting: fresh and (deadman held or not required).
        values: the newest fresh sample's channel values, or None: no correction exists.
        correction: (C,) what to apply: ``values`` while intervening, zeros otherwise.
        sample_age_ms: age of the newest valid sample at this tick, or None if none ever.
        sequence: the newest valid sample's sequence number, or None.
        sender_id: its sender, or None.
        batch: the valid samples of this tick, for logging.
        commands: teacher commands decoded this tick (from the lease holder, or anyone while
            no lease is held).
        counters: totals so far.
        lease_holder: the sender holding the control lease, or None.
        lease_events: lease changes during this poll.
        senders: the latest status of the most recent senders (newest first).
    """

    t_mono_ns: int
    received: bool
    fresh: bool
    deadman: bool
    intervening: bool
    values: tuple[float, ...] | None
    correction: np.ndarray
    sample_age_ms: float | None
    sequence: int | None
    sender_id: int | None
    batch: TeacherBatch
    commands: tuple[wire.TeacherCommand, ...]
    counters: IntakeCounters
    lease_holder: int | None = None
    lease_events: tuple[LeaseEvent, ...] = ()
    senders: tuple[wire.SenderStatus, ...] = ()


class _Inbox:
    """Messages handed over outside Zenoh (``feed``), with optional explicit receipt times."""

    def __init__(self, capacity: int) -> None:
        self.queue: collections.deque[tuple[int | None, bytes]] = collections.deque(maxlen=capacity)

    def put(self, payload: bytes, t_recv_mono_ns: int | None) -> None:
        self.queue.append((t_recv_mono_ns, payload))

    def drain(self, subscriber: Any) -> list[tuple[int | None, bytes]]:
        out: list[tuple[int | None, bytes]] = []
        pop = self.queue.popleft
        while self.queue:
            out.append(pop())
        if subscriber is not None:
            while (sample := subscriber.try_recv()) is not None:
                out.append((None, sample.payload.to_bytes()))
        return out


class CorrectionIntake:
    """Decodes, counts and keeps the newest valid correction; see the module docstring.

    Use :meth:`subscribe` to attach it to a Zenoh session (undeclared by :meth:`close`), or
    hand it bytes with :meth:`feed` (the same decoding and accounting, without Zenoh).
    """

    def __init__(
        self,
        *,
        channels: int = 4,
        space: wire.CorrectionSpace = wire.CorrectionSpace.JOINT,
        staleness_timeout_ms: float = 100.0,
        require_deadman: bool = True,
        queue_capacity: int = 256,
        lease_release_grace_ms: float = 500.0,
    ) -> None:
        self.channels = int(channels)
        self.space = space
        self.staleness_timeout_ns = int(staleness_timeout_ms * 1e6)
        self.require_deadman = bool(require_deadman)
        self.queue_capacity = int(queue_capacity)
        self._inbox = _Inbox(queue_capacity)
        self._command_inbox = _Inbox(queue_capacity)
        self._correction_sub: Any = None
        self._command_sub: Any = None
        self._last_seq: dict[int, int] = {}
        # Per sender: (offset_ns, t_drain_ns when last lowered/relaxed), see the module docstring.
        self._offset: dict[int, tuple[int, int]] = {}
        self._prev_drain_ns: int | None = None
        self._newest: wire.CorrectionSample | None = None
        self._newest_t_recv_ns: int | None = None
        self._arrived = 0
        self._accepted = 0
        self._rejected: dict[str, int] = {}
        self._gaps = 0
        self._gap_events = 0
        self._reordered = 0
        self._duplicates = 0
        self._restarts = 0
        self._commands_accepted = 0
        self._commands_rejected: dict[str, int] = {}
        self._zeros = np.zeros(self.channels)
        self.lease = ControlLease(staleness_timeout_ms=staleness_timeout_ms, release_grace_ms=lease_release_grace_ms,
                                  require_deadman=require_deadman)
        self._sender_status: collections.OrderedDict[int, str] = collections.OrderedDict()

    # -- wiring -------------------------------------------------------------------------
    def subscribe(self, session: Any, keys: Keys) -> CorrectionIntake:
        """Subscribe to the correction and command keys on ``session``."""
        import zenoh

        self._correction_sub = session.declare_subscriber(
            keys.correction, zenoh.handlers.RingChannel(self.queue_capacity))
        self._command_sub = session.declare_subscriber(
            keys.command, zenoh.handlers.RingChannel(self.queue_capacity))
        return self

    def close(self) -> None:
        for sub in (self._correction_sub, self._command_sub):
            if sub is None:
                continue
            try:
                sub.undeclare()
            except Exception as exc:  # noqa: BLE001 - a closed session already undeclared it
                log.debug("undeclaring an intake subscriber: %s", exc)
        self._correction_sub = self._command_sub = None

    def __enter__(self) -> CorrectionIntake:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def feed(self, payload: bytes, t_recv_mono_ns: int | None = None) -> None:
        """Hand over one correction message as if it had arrived on the correction key.

        With ``t_recv_mono_ns`` None the receipt time is estimated at the next poll, as for
        messages from Zenoh.
        """
        self._inbox.put(payload, t_recv_mono_ns)

    def feed_command(self, payload: bytes) -> None:
        self._command_inbox.put(payload, None)

    # -- accounting ---------------------------------------------------------------------
    @staticmethod
    def _count(table: dict[str, int], reason: str) -> None:
        table[reason] = table.get(reason, 0) + 1

    def note_sender(self, sender_id: int | None, status: str) -> None:
        """Remember what was done with a sender's latest message (bounded, newest last)."""
        if sender_id is None:
            return
        table = self._sender_status
        table[sender_id] = status
        table.move_to_end(sender_id)
        while len(table) > _SENDER_TABLE_SIZE:
            table.popitem(last=False)

    def sender_statuses(self) -> tuple[wire.SenderStatus, ...]:
        recent = list(self._sender_status.items())[-wire.MAX_STATE_SENDERS:]
        return tuple(wire.SenderStatus(s, st) for s, st in reversed(recent))

    def _sequence_ok(self, sample: wire.CorrectionSample) -> bool:
        """Count gaps / reorders for this sender; True if the sample is the sender's newest."""
        last = self._last_seq.get(sample.sender_id)
        seq = sample.sequence
        if last is None:
            self._last_seq[sample.sender_id] = seq
            return True
        diff = (seq - last) % _SEQ_MOD
        if diff == 0:
            self._duplicates += 1
            return False
        if diff < _HALF_SEQ:
            if diff > 1:
                self._gaps += diff - 1
                self._gap_events += 1
            self._last_seq[sample.sender_id] = seq
            return True
        if _SEQ_MOD - diff > _RESTART_JUMP:
            self._restarts += 1
            self._last_seq[sample.sender_id] = seq
            self._offset.pop(sample.sender_id, None)
            return True
        self._reordered += 1
        return False

    def _receipt_times(self, samples: list[tuple[int | None, wire.CorrectionSample]], now: int) -> list[int]:
        """Receipt time of each sample (given, or estimated within (previous drain, now])."""
        batch_min: dict[int, int] = {}
        for t_given, sample in samples:
            if t_given is None:
                d = now - sample.t_send_mono_ns
                prev = batch_min.get(sample.sender_id)
                batch_min[sample.sender_id] = d if prev is None else min(prev, d)
        for sender, d in batch_min.items():
            old = self._offset.get(sender)
            if old is None:
                self._offset[sender] = (d, now)
                continue
            relaxed = old[0] + int((now - old[1]) * _OFFSET_RELAX)
            # A jump far beyond any delivery delay is a sender clock reset: start over.
            self._offset[sender] = (d if d - relaxed > _OFFSET_RESET_NS else min(relaxed, d), now)
        lo = self._prev_drain_ns if self._prev_drain_ns is not None else now - self.staleness_timeout_ns
        times = []
        for t_given, sample in samples:
            if t_given is not None:
                times.append(t_given)
            else:
                est = sample.t_send_mono_ns + self._offset[sample.sender_id][0]
                times.append(min(now, max(lo + 1, est)))
        return times

    def counters(self) -> IntakeCounters:
        return IntakeCounters(
            arrived=self._arrived, accepted=self._accepted,
            rejected=dict(self._rejected), gaps=self._gaps, gap_events=self._gap_events,
            reordered=self._reordered, duplicates=self._duplicates, restarts=self._restarts,
            commands_accepted=self._commands_accepted, commands_rejected=dict(self._commands_rejected),
        )

    # -- the tick -----------------------------------------------------------------------
    def poll(self, now_mono_ns: int | None = None) -> IntakeReading:
        """Drain everything that arrived since the last tick and say what holds now."""
        now = time.monotonic_ns() if now_mono_ns is None else now_mono_ns
        raw = self._inbox.drain(self._correction_sub)
        self._arrived += len(raw)
        valid: list[tuple[int | None, wire.CorrectionSample]] = []
        for t_given, payload in raw:
            try:
                sample = wire.decode_correction(payload)
            except wire.WireError as exc:
                self._count(self._rejected, exc.reason)
                self.note_sender(wire.peek_sender_id(payload), exc.reason)
                continue
            if sample.space != self.space:
                self._count(self._rejected, "space")
                self.note_sender(sample.sender_id, "space")
                continue
            if len(sample.values) != self.channels:
                self._count(self._rejected, "channels")
                self.note_sender(sample.sender_id, "channels")
                continue
            valid.append((t_given, sample))
        t_recv = self._receipt_times(valid, now)
        self._prev_drain_ns = now
        admitted = np.ones(len(valid), dtype=bool)
        for i, ((_, sample), t_ns) in enumerate(zip(valid, t_recv)):
            # Sequence accounting first, for every sender: a duplicate or a late sample never
            # reaches the lease (it must not keep a lease alive).
            newest = self._sequence_ok(sample)
            if newest and not self.lease.admit(sample.sender_id, sample.deadman, t_ns):
                admitted[i] = False
                self._count(self._rejected, "not_lease_holder")
                self.note_sender(sample.sender_id, "not_lease_holder")
                continue
            self._accepted += 1
            if newest:
                self.note_sender(sample.sender_id, "holder" if self.lease.holder == sample.sender_id else "accepted")
                self._newest = sample
                self._newest_t_recv_ns = t_ns
        self.lease.expire(now)
        commands = []
        for _, payload in self._command_inbox.drain(self._command_sub):
            try:
                command = wire.decode_command(payload)
            except wire.WireError as exc:
                self._count(self._commands_rejected, exc.reason)
                continue
            if self.lease.holder is not None and command.sender_id != self.lease.holder:
                self._count(self._commands_rejected, "not_lease_holder")
                self.note_sender(command.sender_id, "not_lease_holder")
                continue
            commands.append(command)
            self._commands_accepted += 1
        newest, t_newest = self._newest, self._newest_t_recv_ns
        age_ns = None if t_newest is None else now - t_newest
        fresh = newest is not None and age_ns is not None and age_ns <= self.staleness_timeout_ns
        deadman = bool(fresh and newest is not None and newest.deadman)
        intervening = bool(fresh and (deadman or not self.require_deadman))
        fresh_values = newest.values if (fresh and newest is not None) else None
        correction = (
            np.asarray(fresh_values, dtype=float) if (intervening and fresh_values is not None) else self._zeros.copy()
        )
        n = len(valid)
        samples = [s for _, s in valid]
        batch = TeacherBatch(
            t_recv_mono_ns=np.asarray(t_recv, dtype=np.int64),
            t_send_mono_ns=np.asarray([s.t_send_mono_ns for s in samples], dtype=np.int64),
            sequence=np.asarray([s.sequence for s in samples], dtype=np.int64),
            sender_id=np.asarray([s.sender_id for s in samples], dtype=np.int64),
            deadman=np.asarray([s.deadman for s in samples], dtype=bool),
            values=np.asarray([s.values for s in samples], dtype=float).reshape(n, self.channels),
            admitted=admitted,
        )
        return IntakeReading(
            t_mono_ns=now,
            received=n > 0,
            fresh=fresh,
            deadman=deadman,
            intervening=intervening,
            values=fresh_values,
            correction=correction,
            sample_age_ms=None if age_ns is None else age_ns / 1e6,
            sequence=None if newest is None else newest.sequence,
            sender_id=None if newest is None else newest.sender_id,
            batch=batch,
            commands=tuple(commands),
            counters=self.counters(),
            lease_holder=self.lease.holder,
            lease_events=tuple(self.lease.take_events()),
            senders=self.sender_statuses(),
        )
