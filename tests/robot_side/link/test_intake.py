"""Correction intake over real Zenoh on loopback: rejection by reason, staleness, sequence accounting."""

import dataclasses
import math
import struct
import threading
import time

import numpy as np
import pytest

from robot_side.link import wire
from robot_side.link.intake import CorrectionIntake
from robot_side.link.transport import Keys
from robot_side.link.wire import CorrectionSample, CorrectionSpace

KEYS = Keys("mrmc", "intaketest")
GOOD = (0.05, -0.02, 0.03, 0.01)


def _sample(seq, values=GOOD, deadman=True, sender=1, space=CorrectionSpace.JOINT, session=0):
    return CorrectionSample(seq, time.monotonic_ns(), sender, tuple(values), 0, deadman, space, session)


def _enc(seq, **kw):
    return wire.encode_correction(_sample(seq, **kw))


def _with_float(data: bytes, index: int, value: float) -> bytes:
    """Overwrite channel value ``index`` after encoding (the encoder refuses bad values)."""
    off = len(data) - 4 * (4 - index)
    return data[:off] + struct.pack("<f", value) + data[off + 4:]


def _poll_until(intake, done, timeout_s=5.0):
    """Poll like the loop does until ``done(readings)``; return all readings."""
    readings = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        readings.append(intake.poll())
        if done(readings):
            return readings
        time.sleep(0.005)
    raise AssertionError(f"timed out; last counters {readings[-1].counters}")


def _connected_publisher(robot_session, connect_teacher, intake):
    teacher = connect_teacher()
    pub = teacher.declare_publisher(KEYS.correction)
    # The route exists once a probe arrives; probes are valid samples with seq 0.
    deadline = time.monotonic() + 5
    while intake.counters().accepted == 0 and time.monotonic() < deadline:
        pub.put(_enc(0))
        time.sleep(0.02)
        intake.poll()
    assert intake.counters().accepted > 0, "teacher session never connected"
    return teacher, pub


def test_malformed_messages_rejected_by_reason_and_never_applied(robot_session, connect_teacher):
    intake = CorrectionIntake().subscribe(robot_session, KEYS)
    try:
        _, pub = _connected_publisher(robot_session, connect_teacher, intake)
        before = intake.counters()
        good = _enc(1, values=(0.1, 0.1, 0.1, 0.1))
        bad = {
            "magic": b"XX" + good[2:],
            "size": [good[:-3], good + b"\x00\x00\x00\x00", good[:10]],  # truncated, oversized, short header
            "non_finite": [_with_float(good, 2, math.nan), _with_float(good, 0, math.inf)],
            "range": _with_float(good, 1, 5.0),
            "version": good[:2] + bytes([wire.WIRE_VERSION + 1]) + good[3:],
            "kind": good[:3] + bytes([9]) + good[4:],
            "enum": good[:28] + bytes([7]) + good[29:],  # deadman byte 7
            "space": _enc(2, space=CorrectionSpace.TASK),
            "channels": wire.encode_correction(_sample(3, values=(0.1, 0.1, 0.1))),
        }
        payloads = []
        for reason, data in bad.items():
            payloads.extend(data if isinstance(data, list) else [data])
        pub.put(_enc(10, values=GOOD))
        for p in payloads:
            pub.put(p)
        total = before.accepted + before.rejected_total + 1 + len(payloads)
        readings = _poll_until(intake, lambda rs: rs[-1].counters.accepted + rs[-1].counters.rejected_total >= total)
        reading = readings[-1]
        c = reading.counters
        expected = {r: (len(d) if isinstance(d, list) else 1) for r, d in bad.items()}
        got = {r: c.rejected.get(r, 0) - before.rejected.get(r, 0) for r in expected}
        assert got == expected
        assert c.accepted - before.accepted == 1
        # Only the good sample is the correction; none of the bad values leaked in.
        assert reading.intervening and reading.values == pytest.approx(GOOD, abs=1e-6)
        assert np.allclose(reading.correction, GOOD, atol=1e-6)
        assert [q for r in readings for q in r.batch.sequence.tolist()] == [10]
    finally:
        intake.close()


def test_stream_stopped_with_deadman_held_goes_stale_within_timeout(robot_session, connect_teacher):
    intake = CorrectionIntake(staleness_timeout_ms=100.0).subscribe(robot_session, KEYS)
    try:
        _, pub = _connected_publisher(robot_session, connect_teacher, intake)
        stop = threading.Event()
        last_sent = [0]

        def stream():
            seq = 100
            while not stop.is_set():
                t_send = time.monotonic_ns()
                pub.put(wire.encode_correction(dataclasses.replace(_sample(seq), t_send_mono_ns=t_send)))
                last_sent[0] = t_send
                seq += 1
                time.sleep(0.001)

        thread = threading.Thread(target=stream)
        thread.start()
        time.sleep(0.2)
        reading = intake.poll()
        assert reading.intervening and reading.fresh and reading.deadman
        assert reading.received and len(reading.batch) > 20
        stop.set()
        thread.join()
        t_stop = last_sent[0]  # ages run from the sender's clock: from when the last sample was sent
        went_stale_ns = None
        while time.monotonic_ns() - t_stop < 400e6:
            reading = intake.poll()
            if not reading.intervening:
                went_stale_ns = reading.t_mono_ns
                break
            time.sleep(0.002)
        assert went_stale_ns is not None
        # Stale no later than 100 ms after the last sample (+ polling and delivery slack).
        assert (went_stale_ns - t_stop) / 1e6 < 110.0
        assert (went_stale_ns - t_stop) / 1e6 > 90.0  # and not before its time
        assert reading.values is None and not reading.fresh
        assert np.all(reading.correction == 0.0)
        assert reading.sample_age_ms is not None and reading.sample_age_ms > 100.0
    finally:
        intake.close()


def test_staleness_on_receipt_clock_exactly():
    intake = CorrectionIntake(staleness_timeout_ms=100.0)
    intake.feed(_enc(1), t_recv_mono_ns=1_000_000_000)
    r = intake.poll(1_000_000_000 + 99_000_000)
    assert r.intervening and r.values is not None and not np.all(r.correction == 0)
    r = intake.poll(1_000_000_000 + 101_000_000)
    assert not r.fresh and not r.intervening and r.values is None and np.all(r.correction == 0)
    assert not r.received and r.sample_age_ms == pytest.approx(101.0)


def test_no_correction_is_not_a_zero_correction():
    intake = CorrectionIntake()
    r = intake.poll()
    assert r.values is None and r.sequence is None and r.sample_age_ms is None and not r.received
    intake.feed(_enc(1, values=(0.0, 0.0, 0.0, 0.0)))
    r = intake.poll()
    assert r.values == (0.0, 0.0, 0.0, 0.0) and r.intervening  # the teacher says "zero"
    intake.feed(_enc(2, deadman=False))
    r = intake.poll()
    assert r.fresh and not r.deadman and not r.intervening
    assert r.values == pytest.approx(GOOD) and np.all(r.correction == 0.0)  # received, not applied


def test_deadman_not_required():
    intake = CorrectionIntake(require_deadman=False)
    intake.feed(_enc(1, deadman=False))
    r = intake.poll()
    assert r.intervening and np.allclose(r.correction, GOOD)


def test_sequence_gaps_reordering_duplicates_per_sender():
    intake = CorrectionIntake()
    for seq in (0, 1, 2, 5, 4, 5, 6):
        intake.feed(_enc(seq, values=(seq / 100, 0, 0, 0)))
    for seq in (50, 51, 53):  # another sender, its own numbering
        intake.feed(_enc(seq, sender=2))
    r = intake.poll()
    c = r.counters
    assert (c.gaps, c.gap_events, c.reordered, c.duplicates) == (3, 2, 1, 1)
    # Sender 1 took the lease with its first deadman sample: sender 2's are refused (and logged).
    assert c.accepted == 7 and c.rejected == {"not_lease_holder": 3} and len(r.batch) == 10
    assert list(r.batch.admitted) == [True] * 7 + [False] * 3
    assert r.lease_holder == 1
    # The newest is the holder's last in-order sample (its 6), never the late 4.
    assert r.sequence == 6 and r.sender_id == 1
    intake.feed(_enc(7, values=(0.07, 0, 0, 0)))
    assert intake.poll().values == pytest.approx((0.07, 0, 0, 0), abs=1e-6)
    intake.feed(_enc(3))  # late: older than 7
    r = intake.poll()
    assert r.counters.reordered == 2 and r.sequence == 7


def test_sequence_wraparound_and_sender_restart():
    intake = CorrectionIntake()
    for seq in (0xFFFFFFFE, 0xFFFFFFFF, 0, 1):
        intake.feed(_enc(seq))
    c = intake.poll().counters
    assert c.gaps == 0 and c.reordered == 0
    intake.feed(_enc(500_000))
    intake.feed(_enc(0))  # the teleop process restarted
    c = intake.poll().counters
    assert c.restarts == 1 and c.reordered == 0


def test_a_restarted_sender_applies_from_its_first_sample_and_keeps_the_lease():
    intake = CorrectionIntake()
    for seq in range(3000):  # a first run, well under the backward jump that reads as a restart
        intake.feed(_enc(seq, session=11))
    r = intake.poll()
    assert r.lease_holder == 1 and r.counters.restarts == 0
    # Its last sample lets go of the deadman, as teleop does on exit; then it starts again.
    intake.feed(_enc(3000, deadman=False, session=11, values=(0, 0, 0, 0)))
    intake.poll()
    intake.feed(_enc(0, session=12, values=(0.05, 0, 0, 0)))
    r = intake.poll()
    assert r.intervening and r.values == pytest.approx((0.05, 0, 0, 0), abs=1e-6) and r.sequence == 0
    assert r.counters.restarts == 1 and r.counters.reordered == 0 and r.lease_holder == 1
    assert [(e.holder, e.cause) for e in r.lease_events] == [(1, "restarted")]
    # A straggler of the run that is over is older than what was seen: never applied.
    intake.feed(_enc(2999, session=11))
    r = intake.poll()
    assert r.counters.reordered == 1 and r.counters.restarts == 1 and r.sequence == 0
    # Without a new session, the same backward step is a late packet, not a restart.
    intake.feed(_enc(5, session=12))
    intake.feed(_enc(2, session=12))
    r = intake.poll()
    assert r.counters.reordered == 2 and r.sequence == 5


def test_batch_holds_every_valid_sample_with_receipt_times():
    intake = CorrectionIntake()
    for i in range(5):
        intake.feed(_enc(i, deadman=i % 2 == 0), t_recv_mono_ns=1000 + i)
    intake.feed(b"junk")
    r = intake.poll(2000)
    assert r.batch.t_recv_mono_ns.tolist() == [1000, 1001, 1002, 1003, 1004]
    assert r.batch.deadman.tolist() == [True, False, True, False, True]
    assert r.batch.values.shape == (5, 4)
    assert r.counters.rejected == {"size": 1}


def test_ring_overflow_between_ticks_shows_as_gaps(robot_session, connect_teacher):
    intake = CorrectionIntake(queue_capacity=8).subscribe(robot_session, KEYS)
    try:
        _, pub = _connected_publisher(robot_session, connect_teacher, intake)
        seen0 = intake.counters().accepted
        for seq in range(1, 50):
            pub.put(_enc(seq))
        time.sleep(0.05)  # the loop "stalls": 49 samples arrive, the ring keeps the newest 8
        r = intake.poll()
        assert r.batch.sequence.tolist() == list(range(42, 50))
        assert r.counters.accepted - seen0 == 8
        assert r.counters.gaps == 41 and r.sequence == 49
    finally:
        intake.close()


def test_estimated_receipt_times_follow_the_senders_clock():
    intake = CorrectionIntake()
    t_send0 = 5_000_000_000  # the sender's own clock: unrelated to the robot's
    intake.poll(1_000_000_000)
    for i in range(5):
        intake.feed(wire.encode_correction(CorrectionSample(i, t_send0 + i * 1_000_000, 1, GOOD, 0, True)))
    r = intake.poll(1_020_000_000)
    t = r.batch.t_recv_mono_ns
    # One sender's spacing is kept; the newest is placed at the drain; all in (prev drain, now].
    assert np.diff(t).tolist() == [1_000_000] * 4 and t[-1] == 1_020_000_000
    # Next tick the offset is known: a sample sent 10 ms later is placed 10 ms after the first batch's newest.
    intake.feed(wire.encode_correction(CorrectionSample(5, t_send0 + 14_000_000, 1, GOOD, 0, True)))
    r = intake.poll(1_040_000_000)
    # (+ the 100 ppm relaxation of the offset over the 20 ms tick: 2 us)
    assert r.batch.t_recv_mono_ns[0] == pytest.approx(1_030_000_000, abs=5_000)
    assert r.sample_age_ms == pytest.approx(10.0, abs=0.01)
    # A sample whose send time says it spent 5 s on its way is late: rejected, never the newest.
    intake.feed(wire.encode_correction(CorrectionSample(6, 0, 1, GOOD, 0, True)))
    r = intake.poll(1_060_000_000)
    assert len(r.batch) == 0 and r.counters.rejected == {"late": 1} and r.sequence == 5


def test_a_slow_tick_makes_queued_samples_old_not_late():
    """Samples that reached the robot on time but waited out a slow tick in its own queue are
    kept (logged), not rejected as late; the newest is applied only while fresh."""
    intake = CorrectionIntake()  # staleness 100 ms
    t_send0 = 7_000_000_000
    intake.feed(wire.encode_correction(CorrectionSample(0, t_send0, 1, GOOD, 0, True)))
    intake.poll(1_000_000_000)  # offset learnt: sent at t_send0 = seen at 1.000 s
    # The next tick comes 250 ms late; 1 kHz samples kept arriving meanwhile.
    for i in range(1, 251):
        intake.feed(wire.encode_correction(CorrectionSample(i, t_send0 + i * 1_000_000, 1, GOOD, 0, True)))
    r = intake.poll(1_250_000_000)
    assert r.counters.rejected == {} and len(r.batch) == 250
    assert r.intervening and r.sequence == 250
    # A burst the link held back (sent before the previous poll, by more than the timeout) is late.
    for i in range(251, 261):
        intake.feed(wire.encode_correction(CorrectionSample(i, t_send0 + (i - 251) * 1_000_000 + 100_000_000,
                                                            1, GOOD, 0, True)))
    r = intake.poll(1_270_000_000)
    assert r.counters.rejected == {"late": 10} and len(r.batch) == 0


def test_teacher_commands_decoded_and_counted(robot_session, connect_teacher):
    intake = CorrectionIntake().subscribe(robot_session, KEYS)
    try:
        _, pub = _connected_publisher(robot_session, connect_teacher, intake)
        teacher = connect_teacher()
        cmd_pub = teacher.declare_publisher(KEYS.command)
        cmd = wire.TeacherCommand(1, time.monotonic_ns(), 9, wire.TeacherCommandKind.CORRECT, 0, 3, 11, (0.5,))
        deadline = time.monotonic() + 5
        got = []
        while not got and time.monotonic() < deadline:
            cmd_pub.put(wire.encode_command(cmd))
            cmd_pub.put(b"MR\x01\x02short")
            time.sleep(0.05)
            got = intake.poll().commands
        assert got and got[0].action_code == 3 and got[0].command is wire.TeacherCommandKind.CORRECT
        c = intake.counters()
        assert c.commands_accepted >= 1 and c.commands_rejected.get("size", 0) >= 1
        assert c.rejected_total == 0  # command rejections are kept apart from correction ones
    finally:
        intake.close()
