"""tools.logs.selection: the back-in-band rule, the manual ranges, and the report's counts."""

import numpy as np
import pytest

from robot_side.walk.cycle import MODEL_SENSOR_NAMES, WalkCycle
from tools.logs.selection import SelectionError, parse_range, select
from tools.logs.walk_log import WalkSessionLog

T = 10
ANGLE_X = MODEL_SENSOR_NAMES.index("AngleX")
ACC_Y = MODEL_SENSOR_NAMES.index("AccelerometerY")


def _cycle(mu=0.0, sigma=1.0):
    return WalkCycle(np.zeros((T, 26)), np.full((T, 7), mu), np.full((T, 7), sigma))


def _scenario():
    """A 200-tick session, sigma = 1, with one episode of each kind the rule tells apart."""
    n = 200
    smoothed = np.zeros((n, 7))
    received = np.full((n, 4), np.nan)
    intervening = np.zeros(n, dtype=bool)
    fallen = np.zeros(n, dtype=bool)

    def correct(ticks, value=0.05):
        received[ticks] = value
        intervening[ticks] = True

    smoothed[10:16, ANGLE_X] = 5.0  # out of band, back at tick 16
    correct(np.arange(10, 15))  # 5 good
    smoothed[40:45, ACC_Y] = 0.1  # in band
    correct(np.arange(40, 45))  # 5 during normal walking
    smoothed[70:100, ANGLE_X] = 5.0  # out, and not back within 25 ticks of 70..74
    correct(np.arange(70, 75))  # 5 no return
    smoothed[110:113, ANGLE_X] = [1.6, 2.0, 2.6]  # heading out (>= K/2 and growing), back at 113
    correct(np.arange(110, 113))  # 3 good
    correct(np.array([130]), value=0.0)  # intervening, zero correction: no candidate
    smoothed[150:153, ANGLE_X] = -4.0
    correct(np.arange(150, 153))  # 3 that fell
    smoothed[153:, ANGLE_X] = -0.5  # lying still reads "in band" -- the fall flag decides
    fallen[155:] = True
    return WalkSessionLog(source="scenario", tick=np.arange(n), time_s=np.arange(n) * 0.02,
                          phase=np.arange(n) % T, sensors_raw=smoothed, sensors_smoothed=smoothed,
                          received=received, intervening=intervening, applied=np.nan_to_num(received),
                          fallen=fallen)


def test_rule_keeps_corrections_followed_by_a_return_into_the_band():
    log = _scenario()
    sel = select(log, _cycle())
    r = sel.report
    assert (r["total"], r["intervening"], r["candidates"]) == (200, 22, 21)
    assert (r["rule_kept"], r["removed_in_band"], r["removed_no_return"], r["removed_fell"]) == (8, 5, 5, 3)
    assert r["rule_kept"] + r["removed_in_band"] + r["removed_no_return"] + r["removed_fell"] == r["candidates"]
    assert np.flatnonzero(sel.mask).tolist() == [10, 11, 12, 13, 14, 110, 111, 112]
    assert sel.returned_in_ticks[10] == 6 and sel.returned_in_ticks[14] == 2
    assert r["final"] == 8 and r["manually_included"] == r["manually_excluded"] == 0
    assert "rule kept" in sel.table() and "final selection" in sel.table()


def test_window_and_k_change_the_verdict():
    log = _scenario()
    # W = 3: ticks 10..12 (back after 6..4 ticks) no longer count; 13, 14 (3, 2) still do.
    short = select(log, _cycle(), window_ticks=3)
    assert not short.mask[10:13].any() and short.mask[13:15].all()
    # K = 6: AngleX = 5 is inside the band. 10..12 still count: 5 >= K/2 and it grew over the
    # last 3 ticks (heading out); at 13, 14 it has stayed at 5: "normal walking".
    wide = select(log, _cycle(), k_sigma=6.0)
    assert wide.mask[10:13].all() and not wide.mask[13:15].any()
    # In band: 40..44, 13..14, 73..74 (steady at 5) and 110..112 (below K/2 = 3).
    assert wide.report["removed_in_band"] == 5 + 2 + 2 + 3
    assert np.flatnonzero(wide.mask).tolist() == [10, 11, 12, 70, 71, 72]
    # A larger sigma in the model is the same as a larger K.
    assert np.array_equal(select(log, _cycle(sigma=2.0), k_sigma=3.0).mask,
                          select(log, _cycle(), k_sigma=6.0).mask)


def test_manual_ranges_include_then_exclude_and_are_counted():
    log = _scenario()
    # 0.80..0.88 s = ticks 40..44 (in band): included. 0.20..0.22 s = ticks 10..11: excluded.
    sel = select(log, _cycle(), include=[(0.80, 0.88)], exclude=[(0.20, 0.22)])
    r = sel.report
    assert r["manually_included"] == 5 and r["manually_excluded"] == 2
    assert r["final"] == 8 + 5 - 2
    assert sel.mask[40:45].all() and not sel.mask[10:12].any() and sel.mask[12]
    # Include only adds correction ticks; exclude wins over include.
    sel2 = select(log, _cycle(), include=[(0.0, 4.0)], exclude=[(0.0, 4.0)])
    assert sel2.report["final"] == 0 and sel2.report["manually_included"] == 22 - 8
    assert r["parameters"]["include_s"] == [[0.80, 0.88]]


def test_no_rule_keeps_every_candidate_and_logged_model_is_used_without_a_cycle():
    log = _scenario()
    everything = select(log, _cycle(), use_rule=False)
    assert everything.report["final"] == everything.report["candidates"] == 21
    with pytest.raises(SelectionError, match="no sensor model"):
        select(log, None)
    logged = WalkSessionLog(**{**log.__dict__, "model_mean": np.zeros((200, 7)), "model_std": np.ones((200, 7))})
    assert np.array_equal(select(logged, None).mask, select(log, _cycle()).mask)


def test_bad_parameters_are_named():
    log = _scenario()
    with pytest.raises(SelectionError, match="k_sigma"):
        select(log, _cycle(), k_sigma=0)
    with pytest.raises(SelectionError, match="window_ticks"):
        select(log, _cycle(), window_ticks=0)
    with pytest.raises(SelectionError, match="sensors"):
        select(log, _cycle(), sensors=("Nose",))
    assert parse_range("1.5:3") == (1.5, 3.0)
    with pytest.raises(SelectionError, match="T0:T1"):
        parse_range("1.5-3")
    with pytest.raises(SelectionError, match="before the start"):
        parse_range("3:1")
