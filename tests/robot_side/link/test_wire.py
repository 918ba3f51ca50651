"""Wire schema: round trips, and strict rejection by reason."""

import math
import struct

import pytest

from robot_side.link import wire
from robot_side.link.wire import (
    CorrectionSample,
    CorrectionSpace,
    RobotState,
    TeacherCommand,
    TeacherCommandKind,
    WireError,
)


def _sample(**kw):
    base = dict(sequence=7, t_send_mono_ns=123_456_789, sender_id=42, values=(0.1, -0.2, 0.05, 0.0),
                buttons=0b101, deadman=True, space=CorrectionSpace.JOINT)
    base.update(kw)
    return CorrectionSample(**base)


def test_correction_round_trip():
    msg = _sample()
    back = wire.decode_correction(wire.encode_correction(msg))
    assert back.sequence == 7 and back.sender_id == 42 and back.deadman and back.buttons == 0b101
    assert back.values == pytest.approx(msg.values, abs=1e-7)
    assert back.space is CorrectionSpace.JOINT


def test_command_and_state_round_trip():
    cmd = TeacherCommand(1, 5, 9, TeacherCommandKind.ELABORATE, 2, 3, 77, (1.5, -2.0))
    back = wire.decode_command(wire.encode_command(cmd))
    assert back.command is TeacherCommandKind.ELABORATE and back.decision_seq == 77
    assert back.params == pytest.approx((1.5, -2.0))
    st = RobotState(3, 10, 1000, 17, 0, 0, True, False, (0.0, 1.0, -9.8), (0.01, 0.0, 0.0, -0.01))
    sb = wire.decode_state(wire.encode_state(st))
    assert sb.intervening and not sb.fallen and sb.walk_phase == 17 and sb.tick == 1000
    assert sb.sensors == pytest.approx(st.sensors, rel=1e-6) and len(sb.action) == 4


def _reason(data, decode=wire.decode_correction):
    with pytest.raises(WireError) as err:
        decode(data)
    return err.value.reason


def test_rejections_by_reason():
    good = wire.encode_correction(_sample())
    assert _reason(good[:-1]) == "size"
    assert _reason(good + b"\0\0\0\0") == "size"
    assert _reason(good[:10]) == "size"
    assert _reason(b"XX" + good[2:]) == "magic"
    assert _reason(good[:2] + bytes([wire.WIRE_VERSION + 1]) + good[3:]) == "version"
    assert _reason(good[:3] + bytes([99]) + good[4:]) == "kind"
    assert _reason(wire.encode_state(RobotState(0, 0, 0, 0, 0, 0, False, False))) == "kind"
    nan = good[:-4] + struct.pack("<f", math.nan)
    assert _reason(nan) == "non_finite"
    big = good[:-4] + struct.pack("<f", 50.0)
    assert _reason(big) == "range"
    # A count byte that promises more channels than allowed (after sender_id, session, buttons,
    # deadman, space).
    off = 16 + 14
    assert _reason(good[:off] + bytes([200]) + good[off + 1:]) == "count"


def test_version_3_carries_the_session_and_refuses_version_2_whole():
    msg = _sample()
    back = wire.decode_correction(wire.encode_correction(CorrectionSample(
        msg.sequence, msg.t_send_mono_ns, msg.sender_id, msg.values, deadman=True, session=0xCAFE)))
    assert back.session == 0xCAFE
    cmd = wire.decode_command(wire.encode_command(TeacherCommand(1, 5, 9, TeacherCommandKind.ADVICE, 0, 1, 0,
                                                                 (0.5,), session=77)))
    assert cmd.session == 77 and cmd.sender_id == 9
    # A version-2 correction as the README wrote it (no session): refused as a whole, its
    # sender still found, so the robot can tell it why.
    v2 = (struct.pack("<2sBBIq", b"MR", 2, 1, 5, 0) + struct.pack("<IIBBBx", 4242, 0, 1, 0, 4)
          + struct.pack("<4f", 0.0, 0.0, 0.0, 0.0))
    assert _reason(v2) == "version" and wire.peek_sender_id(v2) == 4242
    st = wire.decode_state(wire.encode_state(RobotState(0, 0, 0, 0, 0, 0, False, False, waiting_estop=True)))
    assert st.waiting_estop and not st.approaching
    st = wire.decode_state(wire.encode_state(RobotState(0, 0, 0, 0, 0, 0, False, False, approaching=True)))
    assert st.approaching and not st.waiting_estop


def test_encoder_refuses_what_decoder_would_reject():
    with pytest.raises(WireError):
        wire.encode_correction(_sample(values=(math.inf,)))
    with pytest.raises(WireError):
        wire.encode_correction(_sample(values=(0.0,) * (wire.MAX_CHANNELS + 1)))


def test_peek_kind():
    assert wire.peek_kind(wire.encode_correction(_sample())) is wire.MessageKind.CORRECTION
