"""Newest-sample correction intake: never blocks the loop, times out stale streams.

Zenoh hands samples to a bounded ``RingChannel`` (Rust side: no Python callback, no GIL at
1 kHz; the oldest are dropped when full, which shows up as sequence gaps); each tick
:meth:`CorrectionIntake.poll` drains it with ``try_recv``, decodes, counts and chooses.

A sample's age comes from its sender's clock (``robot_side.link.sender_clock``): per sender, the
clock offset is estimated as the smallest ``t_drain - t_send`` seen, and a sample's arrival
as ``t_send + offset`` (the log's "teacher_time" timeline). A sample whose age on arrival
exceeds ``late_after_ms`` was held up on its way (a stalled link delivering its backlog) and
is rejected as ``late``: never applied, never the newest. Its wait in the robot's own queue
does not count against it: a sample seen at this poll arrived after the previous poll (each
poll empties the queue), so only its age at the previous poll is surely the link's (a slow
tick makes the queued samples old, not late; they are logged, and the newest of them is
applied only while fresh). The newest sample counts as fresh
while its age is within ``staleness_timeout_ms``. Only differences of one sender's own clock
are used, so the sender may be another process or another machine.

Bounded work and memory: at most ``max_drain_per_tick`` messages are decoded per poll (the
newest; the older ones are dropped unread and counted as ``overflow``), and at most
``max_senders`` senders are tracked (the least recently heard is forgotten, counted).

Restarted senders: a sender that starts again (a new ``mrmc teleop`` with the same
``--sender-id``) begins a new sequence from 0. Its samples carry a new ``session`` (wire
version 3), so its first sample is taken as the newest at once (counted in ``restarts``, its
clock estimate started over, the control lease following it); a straggler of one of its last
few sessions arriving after the new one began counts as ``reordered``. Within one session a
backward jump of more than ``_RESTART_JUMP`` is also taken as a restart (a sender that keeps
its session number).

One controller at a time: every valid sample also goes through the control lease
(:mod:`robot_side.link.lease`); a sample of a sender who does not hold it is refused with reason
``not_lease_holder`` (kept in the batch for the log, never the newest), and so is a command.
What the intake last did with each recent sender is in :attr:`IntakeReading.senders`, for
the state broadcast.

"No correction" and "correction = 0" are different facts: :class:`IntakeReading` has
``values`` None when no fresh sample exists, and ``correction`` zeros whenever the teacher
is not intervening.
"""

from __future__ import annotations

import collections
import logging
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from robot_side.link import wire
from robot_side.link.lease import ControlLease, LeaseEvent
from robot_side.link.sender_clock import SenderClock
from robot_side.link.transport import Keys
from robot_side.link.vocabulary import signal_names

if TYPE_CHECKING:
    from robot_side.config import IntakeConfig

log = logging.getLogger(__name__)

# Rejections that are not wire errors: a well-formed sample the daemon cannot use, or one
# that arrived too late to be used (see the module docstring).
EXTRA_REJECT_REASONS = ("space", "channels", "late", "not_lease_holder")
_HALF_SEQ = 1 << 31
_SEQ_MOD = 1 << 32
# A backward jump this large is a restarted sender, not a late packet.
_RESTART_JUMP = 10_000
# Sessions of one sender remembered as over, so their stragglers are not taken for a restart.
_RETIRED_SESSIONS = 4
# [correction] space -> the wire's space of the teacher's samples.
WIRE_SPACES: dict[str, wire.CorrectionSpace] = {"joint": wire.CorrectionSpace.JOINT,
                                                "task": wire.CorrectionSpace.TASK}


@dataclass
class _Sender:
    """What the intake keeps per sender: its session, its newest sequence number and its clock."""

    last_seq: int
    clock: SenderClock
    session: int = 0
    retired: collections.deque[int] = field(default_factory=lambda: collections.deque(maxlen=_RETIRED_SESSIONS))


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
        restarts: senders that started again (a new session, or a large backward jump).
        commands_accepted / commands_rejected: teacher commands (task domains).
        overflow: messages dropped unread because more than ``max_drain_per_tick`` waited.
        senders_evicted: senders forgotten because more than ``max_senders`` were tracked.
        clock_resyncs: sender clock estimates started over (see ``robot_side.link.sender_clock``).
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
    overflow: int = 0
    senders_evicted: int = 0
    clock_resyncs: int = 0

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
            "overflow": self.overflow, "senders_evicted": self.senders_evicted,
            "clock_resyncs": self.clock_resyncs,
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
        commands: teacher commands decoded this tick.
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

    def drain(self, subscriber: Any, keep: int) -> tuple[list[tuple[int | None, bytes]], int]:
        """The newest ``keep`` messages waiting, and how many older ones were dropped unread.

        At most ``capacity + keep`` are taken from the subscriber, so a flood that refills
        its ring while it is drained cannot hold the tick.
        """
        out: list[tuple[int | None, bytes]] = list(self.queue)
        self.queue.clear()
        if subscriber is not None:
            budget = self.queue.maxlen + keep
            while budget > 0 and (sample := subscriber.try_recv()) is not None:
                out.append((None, sample.payload.to_bytes()))
                budget -= 1
        dropped = max(0, len(out) - keep)
        return (out[dropped:] if dropped else out), dropped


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
        late_after_ms: float | None = None,
        max_drain_per_tick: int = 256,
        max_senders: int = 16,
        clock_resync_ms: float = 1000.0,
        lease_release_grace_ms: float = 500.0,
    ) -> None:
        self.channels = int(channels)
        self.space = space
        self.staleness_timeout_ns = int(staleness_timeout_ms * 1e6)
        self.late_after_ns = int((staleness_timeout_ms if late_after_ms is None else late_after_ms) * 1e6)
        self._last_poll_ns: int | None = None
        self.require_deadman = bool(require_deadman)
        self.queue_capacity = int(queue_capacity)
        if max_drain_per_tick < 1 or max_senders < 1:
            raise ValueError("max_drain_per_tick and max_senders must be >= 1")
        self.max_drain_per_tick = int(max_drain_per_tick)
        self.max_senders = int(max_senders)
        self.clock_resync_ms = float(clock_resync_ms)
        self._inbox = _Inbox(queue_capacity)
        self._command_inbox = _Inbox(queue_capacity)
        self._correction_sub: Any = None
        self._command_sub: Any = None
        # Least recently heard first (an OrderedDict used as a bounded LRU table).
        self._senders: collections.OrderedDict[int, _Sender] = collections.OrderedDict()
        self._senders_evicted = 0
        self._clock_resyncs_forgotten = 0
        self._overflow = 0
        self.lease = ControlLease(staleness_timeout_ms=staleness_timeout_ms, release_grace_ms=lease_release_grace_ms,
                                  require_deadman=require_deadman)
        # What was last done with each sender's messages (bounded like the sender table, LRU).
        self._sender_status: collections.OrderedDict[int, str] = collections.OrderedDict()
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

    @classmethod
    def from_config(cls, config: IntakeConfig, *, space: str, period_s: float) -> CorrectionIntake:
        """The daemon's intake: ``[intake]``, for corrections in ``space`` ("joint" or "task") and
        a control period of ``period_s``."""
        return cls(
            channels=len(signal_names(space)), space=WIRE_SPACES[space],
            # The promise holds end to end: a sample used at a tick is held until the next tick
            # reads again (one period), and that tick's work reaches the joints and the state
            # broadcast within its period (one more); see IntakeConfig.
            staleness_timeout_ms=config.staleness_timeout_ms - 2e3 * period_s,
            late_after_ms=config.staleness_timeout_ms,
            require_deadman=config.require_deadman, queue_capacity=config.queue_capacity,
            max_drain_per_tick=config.max_drain_per_tick, max_senders=config.max_senders,
            clock_resync_ms=config.clock_resync_ms,
            lease_release_grace_ms=config.lease_release_grace_ms,
        )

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
        while len(table) > max(self.max_senders, wire.MAX_STATE_SENDERS):
            table.popitem(last=False)

    def sender_statuses(self) -> tuple[wire.SenderStatus, ...]:
        recent = list(self._sender_status.items())[-wire.MAX_STATE_SENDERS:]
        return tuple(wire.SenderStatus(s, st) for s, st in reversed(recent))

    def _sender(self, sample: wire.CorrectionSample) -> _Sender:
        """The sender's table entry, created (and the least recently heard evicted) as needed."""
        entry = self._senders.get(sample.sender_id)
        if entry is None:
            entry = self._senders[sample.sender_id] = _Sender(
                sample.sequence - 1, SenderClock(resync_ms=self.clock_resync_ms), sample.session)
            while len(self._senders) > self.max_senders:
                _, gone = self._senders.popitem(last=False)
                self._clock_resyncs_forgotten += gone.clock.resyncs
                self._senders_evicted += 1
        else:
            self._senders.move_to_end(sample.sender_id)
        return entry

    def _sequence_ok(self, entry: _Sender, sample: wire.CorrectionSample) -> bool:
        """Count gaps / reorders / restarts for this sender; True if the sample is the sender's newest."""
        seq = sample.sequence
        if sample.session != entry.session:
            if sample.session in entry.retired:
                self._reordered += 1  # a straggler of a session that is over
                return False
            self._restarts += 1
            entry.retired.append(entry.session)
            entry.session = sample.session
            entry.last_seq = seq
            return True
        diff = (seq - entry.last_seq) % _SEQ_MOD
        if diff == 0:
            self._duplicates += 1
            return False
        if diff < _HALF_SEQ:
            if diff > 1:
                self._gaps += diff - 1
                self._gap_events += 1
            entry.last_seq = seq
            return True
        if _SEQ_MOD - diff > _RESTART_JUMP:
            self._restarts += 1
            entry.last_seq = seq
            return True
        self._reordered += 1
        return False

    def _restarted(self, entry: _Sender, sample: wire.CorrectionSample) -> bool:
        if sample.session != entry.session:
            return sample.session not in entry.retired
        diff = (sample.sequence - entry.last_seq) % _SEQ_MOD
        return diff >= _HALF_SEQ and _SEQ_MOD - diff > _RESTART_JUMP

    def _arrivals(self, samples: list[tuple[int | None, wire.CorrectionSample]],
                  now: int, since: int) -> list[tuple[_Sender, int, int]]:
        """(sender entry, estimated arrival, age on arrival) of each sample; see the module docstring."""
        entries = [self._sender(sample) for _, sample in samples]
        # Keyed by the entry itself: a flood of sender ids may evict one within the batch.
        batch_min: dict[int, tuple[_Sender, int]] = {}
        for (t_given, sample), entry in zip(samples, entries):
            if self._restarted(entry, sample):
                entry.clock.reset()  # a new process: a new clock
            d = (now if t_given is None else t_given) - sample.t_send_mono_ns
            prev = batch_min.get(id(entry))
            batch_min[id(entry)] = (entry, d if prev is None else min(prev[1], d))
        for entry, d in batch_min.values():
            entry.clock.observe(d, now, late_after_ns=self.late_after_ns)
        out = []
        for (t_given, sample), entry in zip(samples, entries):
            seen = now if t_given is None else t_given
            estimate = entry.clock.arrival_ns(sample.t_send_mono_ns, seen)
            if t_given is None:
                # Seen now, but arrived after the previous poll (``since``): its age then is the
                # link's delay beyond the fastest delivery, its wait since then our own tick's.
                out.append((entry, estimate, max(0, since - estimate)))
            else:
                # A given receipt time is kept as it is; its delay is still judged from the clock.
                out.append((entry, t_given, seen - estimate))
        return out

    def counters(self) -> IntakeCounters:
        return IntakeCounters(
            arrived=self._arrived, accepted=self._accepted,
            rejected=dict(self._rejected), gaps=self._gaps, gap_events=self._gap_events,
            reordered=self._reordered, duplicates=self._duplicates, restarts=self._restarts,
            commands_accepted=self._commands_accepted, commands_rejected=dict(self._commands_rejected),
            overflow=self._overflow, senders_evicted=self._senders_evicted,
            clock_resyncs=self._clock_resyncs_forgotten + sum(e.clock.resyncs for e in self._senders.values()),
        )

    # -- the tick -----------------------------------------------------------------------
    def poll(self, now_mono_ns: int | None = None) -> IntakeReading:
        """Drain everything that arrived since the last tick and say what holds now."""
        now = time.monotonic_ns() if now_mono_ns is None else now_mono_ns
        raw, dropped = self._inbox.drain(self._correction_sub, self.max_drain_per_tick)
        self._overflow += dropped
        self._arrived += len(raw) + dropped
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
        on_time: list[tuple[int | None, wire.CorrectionSample]] = []
        t_recv: list[int] = []
        admitted: list[bool] = []
        since = now if self._last_poll_ns is None else self._last_poll_ns
        self._last_poll_ns = now
        for (t_given, sample), (entry, arrival, age) in zip(valid, self._arrivals(valid, now, since)):
            if age > self.late_after_ns:
                self._count(self._rejected, "late")
                self.note_sender(sample.sender_id, "late")
                # Its sequence still counts: a later on-time sample is not a "gap".
                self._sequence_ok(entry, sample)
                continue
            on_time.append((t_given, sample))
            t_recv.append(arrival)
            # Sequence accounting first, for every sender: a duplicate or a reordered sample
            # never reaches the lease (it must not keep a lease alive).
            restarts = self._restarts
            in_order = self._sequence_ok(entry, sample)
            if self._restarts != restarts:
                self.lease.follow_restart(sample.sender_id, arrival)
            if in_order and not self.lease.admit(sample.sender_id, sample.deadman, arrival):
                admitted.append(False)
                self._count(self._rejected, "not_lease_holder")
                self.note_sender(sample.sender_id, "not_lease_holder")
                continue
            admitted.append(True)
            self._accepted += 1
            if in_order:
                self.note_sender(sample.sender_id, "holder" if self.lease.holder == sample.sender_id else "accepted")
                self._newest = sample
                self._newest_t_recv_ns = arrival
        valid = on_time
        self.lease.expire(now)
        commands = []
        cmd_raw, cmd_dropped = self._command_inbox.drain(self._command_sub, self.max_drain_per_tick)
        self._overflow += cmd_dropped
        for _, payload in cmd_raw:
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
            admitted=np.asarray(admitted, dtype=bool),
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
