"""The wire schema: the daemon's public interface, shared with the teleop side.

Every message is little-endian, starts with a common header and has a size fixed by its
counts, so a decoder checks the size exactly before reading a value:

    header  (16 bytes)  magic "MR" (2s) | version u8 | kind u8 | sequence u32 | t_send_mono_ns i64

    CORRECTION   (kind 1)  sender_id u32 | session u32 | buttons u32 | deadman u8 | space u8 | n u8 | pad u8
                            | n x float32 channel values
    COMMAND      (kind 2)  sender_id u32 | session u32 | command u8 (1 correct, 2 elaborate, 3 advice)
                            | resolution u8 | action_code u16 | decision_seq u32 | n u8 | pad 3
                            | n x float32 parameters
    ROBOT_STATE  (kind 3)  tick u32 | walk_phase u16 | resolution u8 | flags u8 | action_code u16
                            | n_sensors u8 | n_action u8 | holder_id u32 | stopped_by u32 | n_senders u8
                            | pad 3 | n_sensors x float32 | n_action x float32
                            | n_senders x (sender_id u32 | status u8 | pad 3)
    STOP         (kind 4)  sender_id u32 | cause u8 (1 operator, 2 E-stop endpoint) | pad 3
    ESTOP_CHECKIN (kind 5) sender_id u32 (an E-stop endpoint says it is there)

Decoding is strict: a wrong magic, version, kind or size, a count above its maximum, a
non-finite value or a value outside its allowed range raises a :class:`WireError` whose
``reason`` is one of :data:`REJECT_REASONS`, so callers count rejections by reason.

Versions: the header's version must equal :data:`WIRE_VERSION`; anything else is rejected
with reason ``version`` (never half-decoded), and the daemon reports that reason back to the
sender in its state broadcast (:func:`peek_sender_id` still finds the sender of a correction
or command of another version: its ``sender_id`` has sat at the same offset since version 1).
Version 2 added STOP, ESTOP_CHECKIN and the lease / sender-status fields of ROBOT_STATE; a
version-1 teleop is refused as a whole, so a peer that cannot send STOP cannot correct either.
Version 3 added the sender's ``session`` to CORRECTION and COMMAND (a number the sender picks
anew each time it starts, so a restarted sender whose sequence starts over is told from late
packets at once, see ``robot_side.link.intake``) and two ROBOT_STATE flags that say why nothing
applies (waiting for an E-stop check-in; moving to the walk's start posture); a version-2 peer
is refused as a whole, as a version-1 one was.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass, field

MAGIC = b"MR"
WIRE_VERSION = 3

# Corrections are angles (rad) or foot offsets (m) after the teacher's scaling; anything
# beyond this magnitude is a corrupt or hostile message, never a real correction.
MAX_CORRECTION_ABS = 2.0
MAX_CHANNELS = 16
MAX_COMMAND_PARAMS = 8
MAX_STATE_VALUES = 64
# Robot-state values are sensor readings and actions in SI units; bound them loosely.
MAX_STATE_ABS = 1.0e4
MAX_COMMAND_PARAM_ABS = 1.0e4
# Senders the robot state reports on (the most recent ones).
MAX_STATE_SENDERS = 8

REJECT_REASONS = ("magic", "version", "kind", "size", "count", "non_finite", "range", "enum")

_HEADER = struct.Struct("<2sBBIq")
_CORRECTION_FIXED = struct.Struct("<IIIBBBx")
_COMMAND_FIXED = struct.Struct("<IIBBHIB3x")
_STATE_FIXED = struct.Struct("<IHBBHBBIIB3x")
_SENDER_ENTRY = struct.Struct("<IB3x")
_STOP_FIXED = struct.Struct("<IB3x")
_CHECKIN_FIXED = struct.Struct("<I")


class MessageKind(enum.IntEnum):
    CORRECTION = 1
    COMMAND = 2
    ROBOT_STATE = 3
    STOP = 4
    ESTOP_CHECKIN = 5


class StopCause(enum.IntEnum):
    """Who asked for the emergency stop."""

    # A person: `mrmc stop`, a teleop profile's stop button, the console's stop key.
    OPERATOR = 1
    # An E-stop endpoint (`mrmc estop`) whose STOP key was pressed.
    ESTOP = 2


# What the robot last did with a sender's messages, reported back in its state broadcast.
# "holder": its samples apply (it holds the lease); "accepted": valid, no lease held by anyone;
# the rest are rejection reasons, counted by the daemon under the same name.
SENDER_STATUSES = ("accepted", "holder", "not_lease_holder", "stopped", *REJECT_REASONS, "space", "channels", "late")


class CorrectionSpace(enum.IntEnum):
    """What the channel values of a correction sample mean."""

    # The channels are robot_side.link.vocabulary.SIGNAL_NAMES["joint"]:
    # [C_roll_left, C_pitch_left, C_roll_right, C_pitch_right] in rad (thesis 4.3.2).
    JOINT = 0
    # SIGNAL_NAMES["task"]: [C_x_left, C_y_left, C_x_right, C_y_right] foot offsets in m (thesis 4.3.3).
    TASK = 1


class TeacherCommandKind(enum.IntEnum):
    """A teacher's discrete command: substitute the action, ask for a finer resolution, or
    advise the walk (an A-OPI advice operator: ``action_code`` names it, ``params[0]`` is its
    argument; see ``robot_side.walk.advice.operator_from_command``)."""

    CORRECT = 1
    ELABORATE = 2
    ADVICE = 3


# The advice operators (thesis 4.2.2) an ADVICE command can carry: ``action_code`` is the
# index here, ``params == (argument,)``. The teacher's views bind keys to them; the robot's
# ``robot_side.walk.advice`` implements them.
ADVICE_OPERATORS: tuple[str, ...] = ("ScaleSwing", "ChangeFeetDistance", "ChangeArms")


@dataclass(frozen=True)
class AdviceStep:
    """One advice operator with its argument, as the teacher gives it and the wire carries it."""

    operator: str
    argument: float

    def __post_init__(self) -> None:
        if self.operator not in ADVICE_OPERATORS:
            raise ValueError(f"advice operator {self.operator!r}; allowed: {list(ADVICE_OPERATORS)}")

    def command_fields(self) -> tuple[int, tuple[float, ...]]:
        """(action_code, params) of the ADVICE command that carries this step."""
        return ADVICE_OPERATORS.index(self.operator), (float(self.argument),)


class WireError(ValueError):
    """A message that must not be applied; ``reason`` names why, for counting."""

    def __init__(self, reason: str, detail: str) -> None:
        assert reason in REJECT_REASONS, reason
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


@dataclass(frozen=True)
class CorrectionSample:
    """One teacher sample, sent at ~1 kHz; ``session`` is the sender's run (new at each start)."""

    sequence: int
    t_send_mono_ns: int
    sender_id: int
    values: tuple[float, ...]
    buttons: int = 0
    deadman: bool = False
    space: CorrectionSpace = CorrectionSpace.JOINT
    session: int = 0


@dataclass(frozen=True)
class TeacherCommand:
    """A correct/elaborate/advice command (thesis figs. 3.3, 5.7); ``session`` as a sample's."""

    sequence: int
    t_send_mono_ns: int
    sender_id: int
    command: TeacherCommandKind
    resolution: int
    action_code: int
    decision_seq: int
    params: tuple[float, ...] = ()
    session: int = 0


@dataclass(frozen=True)
class RobotState:
    """The robot's broadcast each tick or decision: resolution, action, sensors.

    The walk daemon (``robot_side.link.state_broadcast``) fills it as its field names say; a task domain
    reuses two fields for its own counters (documented here, named as the walk's):

    Attributes:
        sequence: this broadcast's number.
        tick: walk: the daemon's control tick (50 Hz, from 0); task domains: the decision number.
        walk_phase: walk: the phase t (0..T-1) of the model's action this tick (it stays where
            the walk stopped while the robot holds its safe posture); task domains: the code of
            the skill being run.
        resolution: the resolution of ``action`` (0 for the walk, which has one).
        action_code: a task domain's discrete action (0 for the walk).
        intervening: the teacher is correcting this tick (deadman held, stream fresh, no stop).
        fallen: the robot has fallen.
        sensors: walk: the smoothed ``robot_side.link.vocabulary.MODEL_SENSOR_NAMES``; task domains:
            their state vector.
        action: walk: the correction applied this tick, in the daemon's correction space's
            ``SIGNAL_NAMES`` (zeros when none); task domains: the action's parameters.
        holder_id: the sender holding the control lease, None for none.
        stopped / stopped_by: the emergency stop has latched, and who sent it.
        senders: what the robot did with each recent sender's messages.
        waiting_estop: heartbeat mode, no E-stop endpoint has checked in yet: the robot holds
            its safe posture and applies nothing until one does.
        approaching: the robot is moving to the walk's start posture before the walk's first
            tick: nothing applies yet.
    """

    sequence: int
    t_send_mono_ns: int
    tick: int
    walk_phase: int
    resolution: int
    action_code: int
    intervening: bool
    fallen: bool
    sensors: tuple[float, ...] = field(default=())
    action: tuple[float, ...] = field(default=())
    holder_id: int | None = None
    stopped: bool = False
    stopped_by: int | None = None
    senders: tuple[SenderStatus, ...] = field(default=())
    waiting_estop: bool = False
    approaching: bool = False


@dataclass(frozen=True)
class SenderStatus:
    """What the robot did with one sender's latest message (``status`` in SENDER_STATUSES)."""

    sender_id: int
    status: str


@dataclass(frozen=True)
class StopMessage:
    """Emergency stop: the robot goes to its safe posture and stays there until restarted."""

    sequence: int
    t_send_mono_ns: int
    sender_id: int
    cause: StopCause = StopCause.OPERATOR


@dataclass(frozen=True)
class EstopCheckin:
    """An E-stop endpoint's heartbeat (``[safety] estop_heartbeat_ms``)."""

    sequence: int
    t_send_mono_ns: int
    sender_id: int


_FLAG_INTERVENING = 0x01
_FLAG_FALLEN = 0x02
_FLAG_HOLDER = 0x04
_FLAG_STOPPED = 0x08
_FLAG_STOPPED_BY = 0x10
_FLAG_WAITING_ESTOP = 0x20
_FLAG_APPROACHING = 0x40
_STATE_FLAGS = (_FLAG_INTERVENING | _FLAG_FALLEN | _FLAG_HOLDER | _FLAG_STOPPED | _FLAG_STOPPED_BY
                | _FLAG_WAITING_ESTOP | _FLAG_APPROACHING)


def _check_values(values: tuple[float, ...], limit: float, what: str) -> None:
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise WireError("non_finite", f"{what}[{i}] is {v}")
        if abs(v) > limit:
            raise WireError("range", f"{what}[{i}] = {v} outside +-{limit}")


def _header(kind: MessageKind, sequence: int, t_send_mono_ns: int) -> bytes:
    return _HEADER.pack(MAGIC, WIRE_VERSION, int(kind), sequence & 0xFFFFFFFF, t_send_mono_ns)


def encode_correction(msg: CorrectionSample) -> bytes:
    n = len(msg.values)
    if n > MAX_CHANNELS:
        raise WireError("count", f"{n} channels > {MAX_CHANNELS}")
    _check_values(msg.values, MAX_CORRECTION_ABS, "values")
    return (
        _header(MessageKind.CORRECTION, msg.sequence, msg.t_send_mono_ns)
        + _CORRECTION_FIXED.pack(msg.sender_id, msg.session & 0xFFFFFFFF, msg.buttons, int(msg.deadman),
                                 int(msg.space), n)
        + struct.pack(f"<{n}f", *msg.values)
    )


def encode_command(msg: TeacherCommand) -> bytes:
    n = len(msg.params)
    if n > MAX_COMMAND_PARAMS:
        raise WireError("count", f"{n} params > {MAX_COMMAND_PARAMS}")
    _check_values(msg.params, MAX_COMMAND_PARAM_ABS, "params")
    return (
        _header(MessageKind.COMMAND, msg.sequence, msg.t_send_mono_ns)
        + _COMMAND_FIXED.pack(
            msg.sender_id, msg.session & 0xFFFFFFFF, int(msg.command), msg.resolution, msg.action_code,
            msg.decision_seq, n,
        )
        + struct.pack(f"<{n}f", *msg.params)
    )


def encode_state(msg: RobotState) -> bytes:
    ns, na, nsend = len(msg.sensors), len(msg.action), len(msg.senders)
    if ns > MAX_STATE_VALUES or na > MAX_STATE_VALUES:
        raise WireError("count", f"{ns} sensors / {na} action values > {MAX_STATE_VALUES}")
    if nsend > MAX_STATE_SENDERS:
        raise WireError("count", f"{nsend} senders > {MAX_STATE_SENDERS}")
    _check_values(msg.sensors, MAX_STATE_ABS, "sensors")
    _check_values(msg.action, MAX_STATE_ABS, "action")
    flags = ((_FLAG_INTERVENING if msg.intervening else 0) | (_FLAG_FALLEN if msg.fallen else 0)
             | (_FLAG_HOLDER if msg.holder_id is not None else 0) | (_FLAG_STOPPED if msg.stopped else 0)
             | (_FLAG_STOPPED_BY if msg.stopped_by is not None else 0)
             | (_FLAG_WAITING_ESTOP if msg.waiting_estop else 0) | (_FLAG_APPROACHING if msg.approaching else 0))
    entries = b"".join(_SENDER_ENTRY.pack(e.sender_id & 0xFFFFFFFF, SENDER_STATUSES.index(e.status))
                       for e in msg.senders)
    return (
        _header(MessageKind.ROBOT_STATE, msg.sequence, msg.t_send_mono_ns)
        + _STATE_FIXED.pack(
            msg.tick & 0xFFFFFFFF, msg.walk_phase, msg.resolution, flags, msg.action_code, ns, na,
            (msg.holder_id or 0) & 0xFFFFFFFF, (msg.stopped_by or 0) & 0xFFFFFFFF, nsend,
        )
        + struct.pack(f"<{ns + na}f", *msg.sensors, *msg.action)
        + entries
    )


def encode_stop(msg: StopMessage) -> bytes:
    return (_header(MessageKind.STOP, msg.sequence, msg.t_send_mono_ns)
            + _STOP_FIXED.pack(msg.sender_id & 0xFFFFFFFF, int(msg.cause)))


def encode_checkin(msg: EstopCheckin) -> bytes:
    return (_header(MessageKind.ESTOP_CHECKIN, msg.sequence, msg.t_send_mono_ns)
            + _CHECKIN_FIXED.pack(msg.sender_id & 0xFFFFFFFF))


def peek_kind(data: bytes) -> MessageKind:
    """Check the common header and return the message kind."""
    if len(data) < _HEADER.size:
        raise WireError("size", f"{len(data)} bytes < header {_HEADER.size}")
    magic, version, kind, _, _ = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise WireError("magic", f"magic {magic!r} != {MAGIC!r}")
    if version != WIRE_VERSION:
        raise WireError("version", f"version {version} != {WIRE_VERSION}")
    try:
        return MessageKind(kind)
    except ValueError:
        raise WireError("kind", f"unknown kind {kind}") from None


def peek_sender_id(data: bytes) -> int | None:
    """The sender of a correction, command, STOP or check-in of any version, or None (too short,
    another kind, not ours): enough to tell a sender why its message was refused."""
    if len(data) < _HEADER.size + 4:
        return None
    magic, _, kind, _, _ = _HEADER.unpack_from(data)
    if magic != MAGIC or kind not in (MessageKind.CORRECTION, MessageKind.COMMAND, MessageKind.STOP,
                                      MessageKind.ESTOP_CHECKIN):
        return None
    return struct.unpack_from("<I", data, _HEADER.size)[0]


def _expect(data: bytes, kind: MessageKind) -> tuple[int, int]:
    got = peek_kind(data)
    if got != kind:
        raise WireError("kind", f"expected {kind.name}, got {got.name}")
    _, _, _, seq, t_ns = _HEADER.unpack_from(data)
    return seq, t_ns


def _floats(data: bytes, offset: int, n: int) -> tuple[float, ...]:
    if len(data) != offset + 4 * n:
        raise WireError("size", f"{len(data)} bytes, expected {offset + 4 * n}")
    return struct.unpack_from(f"<{n}f", data, offset)


def decode_correction(data: bytes) -> CorrectionSample:
    seq, t_ns = _expect(data, MessageKind.CORRECTION)
    off = _HEADER.size
    if len(data) < off + _CORRECTION_FIXED.size:
        raise WireError("size", f"{len(data)} bytes is too short for a correction")
    sender, session, buttons, deadman, space, n = _CORRECTION_FIXED.unpack_from(data, off)
    if n > MAX_CHANNELS:
        raise WireError("count", f"{n} channels > {MAX_CHANNELS}")
    if deadman > 1:
        raise WireError("enum", f"deadman byte {deadman}")
    try:
        space_enum = CorrectionSpace(space)
    except ValueError:
        raise WireError("enum", f"unknown correction space {space}") from None
    values = _floats(data, off + _CORRECTION_FIXED.size, n)
    _check_values(values, MAX_CORRECTION_ABS, "values")
    return CorrectionSample(seq, t_ns, sender, values, buttons, bool(deadman), space_enum, session)


def decode_command(data: bytes) -> TeacherCommand:
    seq, t_ns = _expect(data, MessageKind.COMMAND)
    off = _HEADER.size
    if len(data) < off + _COMMAND_FIXED.size:
        raise WireError("size", f"{len(data)} bytes is too short for a command")
    sender, session, command, resolution, action, decision_seq, n = _COMMAND_FIXED.unpack_from(data, off)
    if n > MAX_COMMAND_PARAMS:
        raise WireError("count", f"{n} params > {MAX_COMMAND_PARAMS}")
    try:
        command_enum = TeacherCommandKind(command)
    except ValueError:
        raise WireError("enum", f"unknown command {command}") from None
    params = _floats(data, off + _COMMAND_FIXED.size, n)
    _check_values(params, MAX_COMMAND_PARAM_ABS, "params")
    return TeacherCommand(seq, t_ns, sender, command_enum, resolution, action, decision_seq, params, session)


def decode_state(data: bytes) -> RobotState:
    seq, t_ns = _expect(data, MessageKind.ROBOT_STATE)
    off = _HEADER.size
    if len(data) < off + _STATE_FIXED.size:
        raise WireError("size", f"{len(data)} bytes is too short for a robot state")
    (tick, phase, resolution, flags, action_code, ns, na, holder, stopped_by,
     nsend) = _STATE_FIXED.unpack_from(data, off)
    if ns > MAX_STATE_VALUES or na > MAX_STATE_VALUES:
        raise WireError("count", f"{ns} sensors / {na} action values > {MAX_STATE_VALUES}")
    if nsend > MAX_STATE_SENDERS:
        raise WireError("count", f"{nsend} senders > {MAX_STATE_SENDERS}")
    if flags & ~_STATE_FLAGS:
        raise WireError("enum", f"unknown state flags {flags:#x}")
    off += _STATE_FIXED.size
    entries_at = off + 4 * (ns + na)
    if len(data) != entries_at + nsend * _SENDER_ENTRY.size:
        raise WireError("size", f"{len(data)} bytes, expected {entries_at + nsend * _SENDER_ENTRY.size}")
    values = struct.unpack_from(f"<{ns + na}f", data, off)
    _check_values(values, MAX_STATE_ABS, "state")
    senders = []
    for i in range(nsend):
        sender, status = _SENDER_ENTRY.unpack_from(data, entries_at + i * _SENDER_ENTRY.size)
        if status >= len(SENDER_STATUSES):
            raise WireError("enum", f"unknown sender status {status}")
        senders.append(SenderStatus(sender, SENDER_STATUSES[status]))
    return RobotState(
        seq, t_ns, tick, phase, resolution, action_code,
        bool(flags & _FLAG_INTERVENING), bool(flags & _FLAG_FALLEN),
        tuple(values[:ns]), tuple(values[ns:]),
        holder_id=holder if flags & _FLAG_HOLDER else None, stopped=bool(flags & _FLAG_STOPPED),
        stopped_by=stopped_by if flags & _FLAG_STOPPED_BY else None, senders=tuple(senders),
        waiting_estop=bool(flags & _FLAG_WAITING_ESTOP), approaching=bool(flags & _FLAG_APPROACHING),
    )


def decode_stop(data: bytes) -> StopMessage:
    seq, t_ns = _expect(data, MessageKind.STOP)
    if len(data) != _HEADER.size + _STOP_FIXED.size:
        raise WireError("size", f"{len(data)} bytes, expected {_HEADER.size + _STOP_FIXED.size}")
    sender, cause = _STOP_FIXED.unpack_from(data, _HEADER.size)
    try:
        cause_enum = StopCause(cause)
    except ValueError:
        raise WireError("enum", f"unknown stop cause {cause}") from None
    return StopMessage(seq, t_ns, sender, cause_enum)


def decode_checkin(data: bytes) -> EstopCheckin:
    seq, t_ns = _expect(data, MessageKind.ESTOP_CHECKIN)
    if len(data) != _HEADER.size + _CHECKIN_FIXED.size:
        raise WireError("size", f"{len(data)} bytes, expected {_HEADER.size + _CHECKIN_FIXED.size}")
    (sender,) = _CHECKIN_FIXED.unpack_from(data, _HEADER.size)
    return EstopCheckin(seq, t_ns, sender)
