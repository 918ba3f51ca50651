"""tools.review.summary / `mrmc review`: the summary and the plots' inputs from real .rrd files."""

import json

import numpy as np
import pytest

from robot_side.walk.cycle import MODEL_SENSOR_NAMES, WalkCycle
from tools import cli
from tools.review.summary import (
    band_plot_data,
    intervention_caption,
    intervention_pages,
    intervention_plot_data,
    intervention_runs,
    normal_fit_plot_data,
    review_log,
    review_session,
    summarize,
    viewer_command,
    write_blueprint,
)
from tools.logs.selection import select
from tools.logs.walk_log import WalkSessionLog, read_walk_log, write_walk_rrd

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def daemon_rrd(tmp_path_factory, taught_session):
    rrd = tmp_path_factory.mktemp("review") / "taught.rrd"
    # Two interventions with a pause.
    taught_session(rrd, bursts_s=(0.35, 0.35), sender_id=5,
                          values=lambda seq: (0.02 * np.sin(seq / 20.0), -0.01, 0.015, 0.005))
    return rrd


def _synthetic(n=600, seed=0):
    """Walking with sways out of the band, a teacher correcting each with a sensor-coupled value."""
    rng = np.random.default_rng(seed)
    smoothed = rng.normal(0.0, 0.5, (n, 7))
    smoothed[:, 0] = 3.0 * np.sin(np.arange(n) / 9.0)  # AccX sweeps several V2 counts
    smoothed[:, 1] = 2.0 * np.cos(np.arange(n) / 7.0)
    received = np.full((n, 4), np.nan)
    intervening = np.zeros(n, dtype=bool)
    for start in (50, 200, 400):
        smoothed[start:start + 8, 5] = 4.0  # AngleX out of band ...
        ticks = np.arange(start, start + 30)
        intervening[ticks] = True
        received[ticks] = 0.01 * smoothed[ticks][:, [0, 1, 0, 1]]  # ... back in band after 8 ticks
    period = np.full(n, 20.0)
    period[[10, 11, 300]] = [45.0, 41.0, 39.0]  # two overruns (> 40 ms), one not
    age = np.where(intervening, 2.0, np.nan)
    age[400:403] = 8.0
    age[230:260] = 3315.0  # the teacher gone: the newest sample only grows older (no fresh sample)
    counters = np.zeros((n, 5))
    counters[-1] = [1500, 3, 2, 0, 1]
    return WalkSessionLog(source="synthetic", tick=np.arange(n), time_s=np.arange(n) * 0.02,
                          phase=np.arange(n) % 20, sensors_raw=smoothed, sensors_smoothed=smoothed,
                          received=received, intervening=intervening, applied=np.nan_to_num(received),
                          period_ms=period, sample_age_ms=age, fresh=intervening, counters=counters,
                          fallen=np.zeros(n, dtype=bool), model_mean=np.zeros((n, 7)), model_std=np.ones((n, 7)))


def test_summary_counts_overruns_link_and_interventions():
    lg = _synthetic()
    sel = select(lg)
    s = summarize(lg, sel)
    assert s["ticks"] == 600 and s["duration_s"] == pytest.approx(599 * 0.02)
    assert s["overruns"] == 2
    assert s["intervention_share"] == pytest.approx(90 / 600)
    assert s["link"]["fresh_share"] == pytest.approx(90 / 600)
    assert s["link"]["sample_age_ms"]["p50"] == pytest.approx(2.0)
    assert s["link"]["sample_age_ms"]["p99"] == pytest.approx(8.0)  # the 3315 ms without a teacher do not count
    assert s["link"]["sample_age_ms"]["ticks"] == 90
    assert (s["link"]["gaps"], s["link"]["rejected"], s["link"]["accepted"]) == (2, 3, 1500)
    assert s["selection"]["final"] == sel.report["final"] > 0
    assert s["selection"]["candidates"] == 90


def test_plot_inputs_match_a_direct_computation_from_the_log(tmp_path):
    lg = _synthetic()
    sel = select(lg)
    data = normal_fit_plot_data(lg, sel.mask)
    counts = lg.acc_counts()
    assert [(p["sensor"], p["channel"]) for p in data["panels"]] == [
        ("AccelerometerX", "C_roll_left"), ("AccelerometerX", "C_roll_right"),
        ("AccelerometerY", "C_pitch_left"), ("AccelerometerY", "C_pitch_right")]
    for p, (col, ch) in zip(data["panels"], [(0, 0), (0, 2), (1, 1), (1, 3)]):
        x, y = counts[sel.mask, col], lg.received[sel.mask, ch]
        assert np.array_equal(p["x_counts"], x) and np.array_equal(p["y"], y)
        expected_bins = np.unique(x)
        assert np.array_equal(p["bins"], expected_bins)
        assert np.allclose(p["mean"], [y[x == b].mean() for b in expected_bins])
        assert np.allclose(p["std"], [y[x == b].std() for b in expected_bins], atol=1e-9)
        assert p["n"].sum() == sel.mask.sum()
    # Bands: the cycle's model over the phase, the session's readings by phase.
    cycle = WalkCycle(np.zeros((20, 26)), np.full((20, 7), 0.5), np.full((20, 7), 0.25))
    bands = band_plot_data(lg, cycle)
    angle_x = next(p for p in bands["panels"] if p["sensor"] == "AngleX")
    assert np.allclose(angle_x["upper"], 0.5 + 3 * 0.25) and np.allclose(angle_x["lower"], 0.5 - 3 * 0.25)
    assert np.array_equal(angle_x["reading"], lg.sensors_smoothed[:, MODEL_SENSOR_NAMES.index("AngleX")])
    assert np.array_equal(angle_x["phase"], lg.phase % 20)
    # Without a cycle: the model the daemon logged, per phase.
    logged = band_plot_data(lg)
    assert logged["cycle_length"] == 20 and np.allclose(logged["panels"][0]["upper"], 3.0)
    # Interventions: the three runs, each window around its run.
    assert intervention_runs(lg.intervening) == [(50, 80), (200, 230), (400, 430)]
    windows = intervention_plot_data(lg, sel, max_windows=2)["windows"]
    assert len(windows) == 2
    for w in windows:
        a, b = w["run"]
        lo, hi = w["rows"]
        assert lo <= a < b <= hi and np.array_equal(w["time_s"], lg.time_s[lo:hi])
        assert np.array_equal(w["selected"], sel.mask[lo:hi])
    review = review_log(lg, tmp_path, stem="syn")
    assert len(review.plots) == 3
    assert all(p.read_bytes()[:8] == PNG and p.stat().st_size > 5000 for p in review.plots)


def test_review_of_a_recorded_daemon_session(daemon_rrd, tmp_path):
    review = review_session(daemon_rrd, tmp_path / "out")
    lg = read_walk_log(daemon_rrd)
    s = review.summary
    assert s["ticks"] == len(lg) == 100
    assert s["intervening_ticks"] == int(lg.intervening.sum()) > 20
    assert s["nominal_period_ms"] == pytest.approx(20.0)  # from the pacer's logged period error
    assert s["overruns"] == int(np.sum(lg.period_ms > 40.0))
    assert 0 < s["link"]["fresh_share"] < 1  # the teacher paused and stopped
    assert s["link"]["accepted"] == int(lg.counters[-1, 0]) > 100
    assert len(intervention_runs(lg.intervening)) == 2
    bands = review.data["bands"]["panels"][0]
    assert np.array_equal(bands["reading"], lg.sensors_smoothed[:, 0])
    assert [p.name for p in review.plots] == ["taught_bands.png", "taught_normal_fits.png",
                                               "taught_interventions.png"]
    assert all(p.read_bytes()[:8] == PNG for p in review.plots)


def test_cli_json_is_one_object_and_names_the_plots(tmp_path, capsys):
    rrd = write_walk_rrd(_synthetic(), tmp_path / "syn.rrd")
    rc = cli.main(["review", str(rrd), "--out", str(tmp_path / "plots"), "--json", "--exclude", "0:2"])
    out = capsys.readouterr().out
    assert rc == 0
    result = json.loads(out)  # exactly one JSON document
    assert result["summary"]["ticks"] == 600 and result["summary"]["overruns"] == 2
    assert result["summary"]["selection"]["manually_excluded"] > 0
    assert len(result["plots"]) == 3 and all((tmp_path / "plots" / p.split("/")[-1]).exists() for p in result["plots"])
    # Text mode and a clear error for a file that is not a recording.
    assert cli.main(["review", str(rrd), "--out", str(tmp_path / "plots")]) == 0
    assert "intervention" in capsys.readouterr().out
    bad = tmp_path / "bad.rrd"
    bad.write_bytes(b"not a recording at all")
    assert cli.main(["review", str(bad)]) == 2


def test_viewer_command_and_layout_file(tmp_path):
    rrd = write_walk_rrd(_synthetic(), tmp_path / "s.rrd")
    rbl = write_blueprint(rrd, tmp_path / "s.rbl")
    assert rbl.exists() and rbl.read_bytes()[:4] == b"RRF2"
    cmd = viewer_command(rrd, rbl)
    assert cmd[1:3] == ["-m", "rerun"] and cmd[3:] == [str(rrd), str(rbl)]


def test_every_intervention_is_drawn_long_ones_in_windows_and_the_caption_says_so(tmp_path):
    lg = _synthetic(n=3000)
    lg.intervening[:] = False
    runs = [(50, 80), (200, 230), (400, 1650), (1800, 1840), (2000, 2030), (2200, 2230), (2400, 2430), (2600, 2630)]
    for a, b in runs:
        lg.intervening[a:b] = True
    data = intervention_plot_data(lg, select(lg), window_ticks=250)
    assert data["n_interventions"] == len(runs)
    assert sorted({w["intervention"] for w in data["windows"]}) == list(range(1, len(runs) + 1))
    long_parts = [w for w in data["windows"] if w["intervention"] == 3]
    assert [w["part"] for w in long_parts] == [(k, 5) for k in range(1, 6)]  # 1250 ticks in windows of 250
    assert [w["run"] for w in long_parts] == [(400 + 250 * k, 650 + 250 * k) for k in range(5)]
    covered = np.zeros(len(lg), dtype=bool)
    for w in data["windows"]:
        covered[w["run"][0]:w["run"][1]] = True
    assert np.array_equal(covered, lg.intervening)  # nothing the teacher did is left out
    pages = intervention_pages(data, per_page=6)
    assert [len(p) for p in pages] == [6, 6]
    assert intervention_caption(data, pages[0], 1, 2).startswith("interventions 1-3 of 8 (every one; page 1 of 2)")
    assert "longer than 5 s is split" in intervention_caption(data, pages[1], 2, 2)
    review = review_log(lg, tmp_path, stem="many")
    assert [p.name for p in review.plots][2:] == ["many_interventions.png", "many_interventions_p2.png"]
