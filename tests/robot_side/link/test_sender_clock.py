"""The per-sender clock-offset estimate: delay, drift, restarts and clock jumps (robot_side.link.sender_clock)."""

from robot_side.link import wire
from robot_side.link.intake import CorrectionIntake
from robot_side.link.sender_clock import SenderClock

MS = 1_000_000
LATE = 100 * MS


def _stream(clock: SenderClock, *, t_robot0: int, t_send0: int, ms: int, delay_ms: float = 0.2, step_ms: int = 20):
    """Observe one drain every ``step_ms`` of a sender whose samples take ``delay_ms``."""
    for k in range(0, ms, step_ms):
        now = t_robot0 + k * MS
        clock.observe(int((now - (t_send0 + k * MS - int(delay_ms * MS)))), now, late_after_ns=LATE)


def test_age_is_the_delay_beyond_the_shortest_delivery():
    clock = SenderClock()
    # Robot time minus sender time, shortest delivery included: the sender's clock is 5 s behind.
    clock.observe(5_000 * MS, 1_000 * MS, late_after_ns=LATE)
    # A sample sent 250 ms before "now" (on the sender's clock), seen now: 250 ms old.
    assert clock.age_ns(1_000 * MS - 5_000 * MS - 250 * MS, 1_000 * MS) == 250 * MS


def test_a_backward_clock_jump_is_resynchronised_after_clock_resync_ms():
    clock = SenderClock(resync_ms=1000.0)
    _stream(clock, t_robot0=0, t_send0=10_000 * MS, ms=1000)
    offset = clock.offset_ns
    # The sender's clock jumps back 5 s: every sample now looks 5 s late.
    _stream(clock, t_robot0=1000 * MS, t_send0=10_000 * MS + 1000 * MS - 5_000 * MS, ms=900)
    assert clock.resyncs == 0 and clock.offset_ns - offset < MS  # still judged late (rejected)
    _stream(clock, t_robot0=1900 * MS, t_send0=10_000 * MS + 1900 * MS - 5_000 * MS, ms=300)
    assert clock.resyncs == 1 and abs(clock.offset_ns - (offset + 5_000 * MS)) < MS


def test_a_forward_jump_and_drift_are_tracked_without_resync():
    clock = SenderClock()
    _stream(clock, t_robot0=0, t_send0=0, ms=500)
    _stream(clock, t_robot0=500 * MS, t_send0=500 * MS + 3_000 * MS, ms=500)  # jumps 3 s ahead
    assert clock.resyncs == 0 and abs(clock.offset_ns + 3_000 * MS) < MS
    # A sender clock 50 ppm slow: over 100 s the relaxed minimum follows (relax 100 ppm).
    slow = SenderClock()
    for k in range(0, 100_000, 20):
        now = k * MS
        slow.observe(int(now * 50e-6) + MS // 5, now, late_after_ns=LATE)
    t_send = 100_000 * MS - int(100_000 * MS * 50e-6)
    assert abs(slow.age_ns(t_send, 100_000 * MS + MS // 5)) < 3 * MS


def test_a_restarted_sender_gets_a_new_estimate_in_the_intake():
    intake = CorrectionIntake()
    good = (0.1, 0.0, 0.0, 0.0)
    for i in range(5):
        intake.feed(wire.encode_correction(wire.CorrectionSample(100_000 + i, 50_000 * MS + i * MS, 3, good, 0, True)))
        r = intake.poll(1_000 * MS + i * MS)
    assert r.intervening
    # The same sender id restarts (sequence back to 0) on a machine whose clock was reset: its
    # t_send is 40 s "earlier". Not late: the restart starts a new estimate.
    intake.feed(wire.encode_correction(wire.CorrectionSample(0, 10_000 * MS, 3, good, 0, True)))
    r = intake.poll(1_010 * MS)
    assert r.counters.restarts == 1 and r.counters.rejected == {} and r.intervening and r.sequence == 0
