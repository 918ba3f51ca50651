"""RatePacer: deadline pacing, overruns re-anchor instead of bursting, timed sections."""

import time

import pytest

from robot_side.common.pacing import RatePacer


def test_paces_at_rate_on_average():
    pacer = RatePacer(200.0)
    pacer.wait_next()
    t0 = time.perf_counter()
    for _ in range(40):
        pacer.wait_next()
    elapsed = time.perf_counter() - t0
    assert elapsed == pytest.approx(40 / 200.0, rel=0.1)
    assert pacer.ticks == 40
    assert pacer.overruns == 0
    assert abs(pacer.last_period_error_s) < 0.004


def test_overrun_counted_and_reanchored_without_burst():
    pacer = RatePacer(100.0)
    pacer.wait_next()
    time.sleep(0.035)  # 3.5 periods of work
    assert pacer.wait_next() is True
    assert pacer.overruns == 1 and pacer.late == 1
    assert pacer.late_by_max_s > 0.02
    # No catch-up burst: the next tick still waits about one full period.
    t0 = time.perf_counter()
    assert pacer.wait_next() is False
    assert time.perf_counter() - t0 > 0.007


def test_small_lateness_is_late_but_not_overrun():
    pacer = RatePacer(50.0)
    pacer.wait_next()
    time.sleep(0.025)  # 5 ms past the 20 ms deadline
    assert pacer.wait_next() is True
    assert pacer.late == 1 and pacer.overruns == 0


def test_sections_accumulate_and_reset():
    pacer = RatePacer(1000.0)
    for _ in range(3):
        with pacer.section("work"):
            time.sleep(0.002)
    s = pacer.sections["work"]
    assert s.count == 3 and s.total_s >= 0.006 and s.max_s >= s.mean_s > 0.0
    assert pacer.report()["sections_ms"]["work"]["count"] == 3
    pacer.reset()
    assert pacer.sections == {} and pacer.ticks == 0


def test_rejects_bad_rate():
    with pytest.raises(ValueError):
        RatePacer(0.0)
