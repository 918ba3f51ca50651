"""The emergency stop (robot_side.safety.emergency_stop): latched STOP, the heartbeat mode, the wire."""

import pytest

from robot_side.link import wire
from robot_side.safety.emergency_stop import EmergencyStop

MS = 1_000_000


def _stop(sender=5, cause=wire.StopCause.OPERATOR):
    return wire.encode_stop(wire.StopMessage(0, 0, sender, cause))


def test_stop_latches_on_the_first_poll_after_receipt():
    es = EmergencyStop()
    assert not es.poll(0, 0).holding
    es.feed_stop(_stop(sender=0xDEAD))
    s = es.poll(1, 20 * MS)
    assert s.stopped and s.holding and s.stop_tick == 1 and s.stopped_by == 0xDEAD
    assert s.cause == "stop_command" and s.stop_mono_ns == 20 * MS
    s = es.poll(500, 10_000 * MS)                 # latched: no message needed to stay stopped
    assert s.stopped and s.stop_tick == 1
    es.feed_stop(b"MR\x02\x04garbage")
    es.poll(501, 10_020 * MS)
    assert es.counters.rejected == {"size": 1} and es.counters.stops_received == 1


def test_heartbeat_waits_for_an_endpoint_then_stops_when_it_goes_quiet():
    es = EmergencyStop(heartbeat_ms=200)
    checkin = wire.encode_checkin(wire.EstopCheckin(0, 0, 77))
    s = es.poll(0, 0)
    assert s.waiting and s.holding and not s.stopped   # no endpoint yet: safe posture, not latched
    for k in range(1, 20):
        es.feed_checkin(checkin)
        s = es.poll(k, k * 20 * MS)
        assert not s.holding
    # The endpoint dies after tick 19's check-in (which arrived after tick 18's poll, 360 ms).
    k = 20
    while not s.stopped:
        s = es.poll(k, k * 20 * MS)
        k += 1
    assert s.cause == "estop_heartbeat_lost" and s.stopped_by == 77
    assert s.stop_mono_ns - 360 * MS <= (200 + 20) * MS
    es.feed_checkin(checkin)
    assert es.poll(k, k * 20 * MS).stopped            # a late check-in does not un-latch it


def test_wire_round_trips_and_refuses_bad_stops():
    msg = wire.StopMessage(7, 123, 0xFFFFFFFF, wire.StopCause.ESTOP)
    assert wire.decode_stop(wire.encode_stop(msg)) == msg
    ci = wire.EstopCheckin(1, 2, 3)
    assert wire.decode_checkin(wire.encode_checkin(ci)) == ci
    bad = bytearray(wire.encode_stop(msg))
    bad[-4] = 9
    with pytest.raises(wire.WireError) as exc:
        wire.decode_stop(bytes(bad))
    assert exc.value.reason == "enum"
    state = wire.RobotState(1, 2, 3, 4, 0, 0, True, False, (0.5,), (0.25,), holder_id=0, stopped=True,
                            stopped_by=9, senders=(wire.SenderStatus(0, "holder"), wire.SenderStatus(4, "version")))
    assert wire.decode_state(wire.encode_state(state)) == state
    assert wire.peek_sender_id(wire.encode_stop(msg)) == 0xFFFFFFFF
