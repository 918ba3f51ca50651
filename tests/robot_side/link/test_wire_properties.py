"""Property tests of the wire schema and the intake (hypothesis).

For every message kind: encode/decode round trip; any byte mutation, truncation or
extension either raises WireError (and nothing else) or decodes to a message the schema
allows; the intake never applies a message that does not decode.
"""

import math
import struct

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robot_side.link import wire
from robot_side.link.intake import CorrectionIntake

u32 = st.integers(0, 2**32 - 1)
i64 = st.integers(-(2**63), 2**63 - 1)


def f32(limit: float):
    return st.floats(-limit, limit, allow_nan=False, allow_infinity=False, width=32)


corrections = st.builds(
    wire.CorrectionSample, sequence=u32, t_send_mono_ns=i64, sender_id=u32,
    values=st.lists(f32(wire.MAX_CORRECTION_ABS), max_size=wire.MAX_CHANNELS).map(tuple),
    buttons=u32, deadman=st.booleans(), space=st.sampled_from(wire.CorrectionSpace), session=u32)
commands = st.builds(
    wire.TeacherCommand, sequence=u32, t_send_mono_ns=i64, sender_id=u32,
    command=st.sampled_from(wire.TeacherCommandKind), resolution=st.integers(0, 255),
    action_code=st.integers(0, 2**16 - 1), decision_seq=u32,
    params=st.lists(f32(wire.MAX_COMMAND_PARAM_ABS), max_size=wire.MAX_COMMAND_PARAMS).map(tuple), session=u32)
states = st.builds(
    wire.RobotState, sequence=u32, t_send_mono_ns=i64, tick=u32, walk_phase=st.integers(0, 2**16 - 1),
    resolution=st.integers(0, 255), action_code=st.integers(0, 2**16 - 1), intervening=st.booleans(),
    fallen=st.booleans(),
    sensors=st.lists(f32(wire.MAX_STATE_ABS), max_size=wire.MAX_STATE_VALUES).map(tuple),
    action=st.lists(f32(wire.MAX_STATE_ABS), max_size=wire.MAX_STATE_VALUES).map(tuple),
    holder_id=st.none() | u32, stopped=st.booleans(), stopped_by=st.none() | u32,
    senders=st.lists(st.builds(wire.SenderStatus, sender_id=u32, status=st.sampled_from(wire.SENDER_STATUSES)),
                     max_size=wire.MAX_STATE_SENDERS).map(tuple),
    waiting_estop=st.booleans(), approaching=st.booleans())
stops = st.builds(wire.StopMessage, sequence=u32, t_send_mono_ns=i64, sender_id=u32,
                  cause=st.sampled_from(wire.StopCause))
checkins = st.builds(wire.EstopCheckin, sequence=u32, t_send_mono_ns=i64, sender_id=u32)

KINDS = {
    "correction": (corrections, wire.encode_correction, wire.decode_correction),
    "command": (commands, wire.encode_command, wire.decode_command),
    "state": (states, wire.encode_state, wire.decode_state),
    "stop": (stops, wire.encode_stop, wire.decode_stop),
    "checkin": (checkins, wire.encode_checkin, wire.decode_checkin),
}
ALL_DECODERS = tuple(d for _, _, d in KINDS.values())


@st.composite
def mutated(draw, kind: str):
    """A valid message of ``kind`` with byte flips, a truncation and/or an extension."""
    strategy, encode, _ = KINDS[kind]
    data = bytearray(encode(draw(strategy)))
    for _ in range(draw(st.integers(0, 4))):
        if data:
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    cut = draw(st.integers(0, len(data)))
    if draw(st.booleans()):
        data = data[:cut]
    data += draw(st.binary(max_size=draw(st.sampled_from([0, 0, 4, 40]))))
    return bytes(data)


def _allowed(msg) -> bool:
    """What the schema allows of a decoded message, checked independently of the decoder."""
    if isinstance(msg, wire.CorrectionSample):
        vals, limit = msg.values, wire.MAX_CORRECTION_ABS
        return len(vals) <= wire.MAX_CHANNELS and all(math.isfinite(v) and abs(v) <= limit for v in vals)
    if isinstance(msg, wire.TeacherCommand):
        vals, limit = msg.params, wire.MAX_COMMAND_PARAM_ABS
        return len(vals) <= wire.MAX_COMMAND_PARAMS and all(math.isfinite(v) and abs(v) <= limit for v in vals)
    if isinstance(msg, wire.StopMessage):
        return msg.cause in set(wire.StopCause)
    if isinstance(msg, wire.EstopCheckin):
        return True
    if any(e.status not in wire.SENDER_STATUSES for e in msg.senders):
        return False
    vals = msg.sensors + msg.action
    return all(math.isfinite(v) and abs(v) <= wire.MAX_STATE_ABS for v in vals)


def _decode_or_reason(decode, data: bytes):
    try:
        return decode(data), None
    except wire.WireError as exc:  # the only exception a decoder may raise
        assert exc.reason in wire.REJECT_REASONS
        return None, exc.reason


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(sorted(KINDS)), st.data())
def test_round_trip_every_kind(kind, data):
    strategy, encode, decode = KINDS[kind]
    msg = data.draw(strategy)
    encoded = encode(msg)
    assert decode(encoded) == msg
    assert encode(decode(encoded)) == encoded
    # Only the decoder of its own kind accepts it.
    for other in ALL_DECODERS:
        if other is not decode:
            assert _decode_or_reason(other, encoded)[1] == "kind"


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(sorted(KINDS)), st.data())
def test_mutations_raise_wire_error_only_or_decode_to_an_allowed_message(kind, data):
    blob = data.draw(mutated(kind))
    for decode in ALL_DECODERS:
        msg, reason = _decode_or_reason(decode, blob)
        if msg is not None:
            assert _allowed(msg)
            # Whatever decodes is what its own encoding says (pad bytes aside).
            assert decode(KINDS_BY_DECODER[decode](msg)) == msg


KINDS_BY_DECODER = {d: e for _, e, d in KINDS.values()}


@settings(max_examples=500, deadline=None)
@given(st.binary(max_size=200))
def test_random_bytes_raise_wire_error_only(blob):
    for decode in ALL_DECODERS:
        msg, _ = _decode_or_reason(decode, blob)
        assert msg is None or _allowed(msg)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.one_of(mutated("correction"), mutated("command"), st.binary(max_size=80)),
                min_size=1, max_size=30))
def test_the_intake_never_applies_what_does_not_decode(blobs):
    intake = CorrectionIntake(channels=4, require_deadman=False)
    good = wire.encode_correction(wire.CorrectionSample(1, 1_000, 99, (0.1, 0.2, 0.3, 0.4), 0, True))
    intake.feed(good, t_recv_mono_ns=1_000)
    assert intake.poll(1_000).values == tuple(np.float32(v) for v in (0.1, 0.2, 0.3, 0.4))
    decodable = []
    for blob in blobs:
        intake.feed(blob, t_recv_mono_ns=2_000)
        msg, _ = _decode_or_reason(wire.decode_correction, blob)
        if msg is not None:
            decodable.append(msg)
    reading = intake.poll(2_000)  # never raises
    c = reading.counters
    # Every message is counted once: accepted, or rejected by a reason.
    assert c.arrived == 1 + len(blobs) == c.accepted + c.rejected_total
    assert c.accepted <= 1 + len(decodable)
    # What the intake holds as the newest came from the good sample or a message that decodes.
    allowed_values = {(0.1, 0.2, 0.3, 0.4)} | {m.values for m in decodable}
    newest = reading.values
    assert newest is None or any(np.allclose(newest, v, atol=1e-6) for v in allowed_values if len(v) == 4)
    if not decodable:
        assert c.accepted == 1 and reading.sequence == 1 and reading.sender_id == 99


def test_struct_layouts_are_what_the_readme_says():
    # The README's header: magic "MR" | version u8 | kind u8 | sequence u32 | t_send i64 (16 bytes).
    b = wire.encode_correction(wire.CorrectionSample(7, -5, 3, (1.0,), 9, True, wire.CorrectionSpace.TASK, 0xBEEF))
    assert struct.unpack_from("<2sBBIq", b) == (b"MR", wire.WIRE_VERSION, 1, 7, -5)
    # Version 3: sender_id | session | buttons | deadman | space | n | pad.
    assert struct.unpack_from("<IIIBBBx", b, 16) == (3, 0xBEEF, 9, 1, 1, 1) and len(b) == 16 + 16 + 4
