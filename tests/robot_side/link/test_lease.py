"""The control lease (robot_side.link.lease) and its use by the intake: one teacher at a time."""

import numpy as np

from robot_side.link import wire
from robot_side.link.intake import CorrectionIntake
from robot_side.link.lease import ControlLease

MS = 1_000_000


def test_first_deadman_sample_takes_the_lease_and_others_are_refused():
    lease = ControlLease(staleness_timeout_ms=100, release_grace_ms=500)
    assert lease.admit(2, False, 0)              # no deadman: admitted, takes nothing
    assert lease.holder is None
    assert lease.admit(1, True, 1 * MS) and lease.holder == 1
    assert not lease.admit(2, True, 2 * MS)      # another teacher, deadman held: refused
    assert lease.admit(1, True, 50 * MS)
    assert not lease.admit(2, True, 149 * MS)    # 99 ms after the holder's last: still its lease
    assert lease.admit(2, True, 151 * MS)        # 101 ms: stale, the next teacher takes it
    assert lease.holder == 2 and lease.grants == 2 and lease.refused == 2
    causes = [(e.cause, e.holder, e.previous) for e in lease.take_events()]
    assert causes == [("taken", 1, None), ("stale", None, 1), ("taken", 2, None)]


def test_letting_go_of_the_deadman_ends_the_lease_after_the_grace():
    lease = ControlLease(staleness_timeout_ms=100, release_grace_ms=300)
    assert lease.admit(1, True, 0)
    for t in range(10, 300, 10):                 # streaming, deadman released since 10 ms
        assert lease.admit(1, False, t * MS)
        assert not lease.admit(2, True, t * MS)
    lease.admit(1, False, 311 * MS)              # 301 ms after letting go
    assert lease.holder is None
    assert lease.admit(2, True, 312 * MS) and lease.holder == 2
    # Pressing again within the grace keeps it.
    lease2 = ControlLease(staleness_timeout_ms=100, release_grace_ms=300)
    lease2.admit(1, True, 0)
    lease2.admit(1, False, 10 * MS)
    lease2.admit(1, True, 60 * MS)
    lease2.expire(160 * MS + 1)
    assert lease2.holder is None                 # ... stale by then, not released
    assert [e.cause for e in lease2.take_events()] == ["taken", "stale"]


def _enc(seq, sender, values, deadman=True, t_send_ns=0):
    return wire.encode_correction(wire.CorrectionSample(seq, t_send_ns, sender, values, 0, deadman))


def _feed(intake, seq, sender, values, t_ns):
    """A sample sent and received at t_ns (one clock: no delivery delay)."""
    intake.feed(_enc(seq, sender, values, t_send_ns=t_ns), t_recv_mono_ns=t_ns)


def test_intake_applies_only_the_holder_and_reports_each_sender():
    intake = CorrectionIntake(staleness_timeout_ms=100)
    a, b = (0.1, 0.0, 0.0, 0.0), (-0.1, 0.0, 0.0, 0.0)
    t = 0
    applied = []
    for k in range(20):
        t = k * 20 * MS
        for i in range(5):                       # both teachers stream, interleaved
            _feed(intake, 5 * k + i, 1, a, t - (5 - i) * MS)
            _feed(intake, 5 * k + i, 2, b, t - (5 - i) * MS)
        r = intake.poll(t)
        applied.append(r.correction[0])
        assert r.lease_holder == 1
        assert list(r.batch.admitted) == [True, False] * 5
    assert np.allclose(applied, 0.1)            # never teacher 2's -0.1
    statuses = {e.sender_id: e.status for e in r.senders}
    assert statuses == {1: "holder", 2: "not_lease_holder"}
    c = intake.counters()
    assert c.rejected == {"not_lease_holder": 100} and c.accepted == 100
    # A version-1 peer is refused by reason "version", and told so under its own id.
    v1 = bytearray(_enc(0, 3, a, t_send_ns=t + MS))
    v1[2] = 1
    intake.feed(bytes(v1), t_recv_mono_ns=t + MS)
    r = intake.poll(t + 20 * MS)
    assert {e.sender_id: e.status for e in r.senders}[3] == "version"
    assert r.counters.rejected["version"] == 1
    # Teacher 1 goes silent: 100 ms later teacher 2's next sample (1 kHz) takes over.
    t0 = t
    for k in range(1, 10):
        t = t0 + k * 20 * MS
        for i in range(20):
            _feed(intake, 1000 + 20 * k + i, 2, b, t - (19 - i) * MS)
        r = intake.poll(t)
        if r.lease_holder == 2:
            break
    assert r.lease_holder == 2 and r.correction[0] == np.float32(-0.1)
    # Teacher 1's last sample was received at t0 - 1 ms; the takeover tick is within 100 ms + one tick.
    assert t - (t0 - MS) <= (100 + 20) * MS


def test_commands_from_a_non_holder_are_refused():
    intake = CorrectionIntake()
    _feed(intake, 0, 1, (0.0,) * 4, 0)
    cmd = wire.TeacherCommand(0, 0, 2, wire.TeacherCommandKind.ADVICE, 0, 0, 0, (0.9,))
    intake.feed_command(wire.encode_command(cmd))
    r = intake.poll(MS)
    assert r.commands == () and r.counters.commands_rejected == {"not_lease_holder": 1}
