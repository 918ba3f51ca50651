"""The soak benchmark at a tiny size: a real daemon and teleop; its slopes on known series."""

import json
import subprocess
import sys

import numpy as np

from tools.bench.soak import slope_per_hour


def test_bench_soak_json_at_tiny_size(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "tools.cli", "bench", "soak", "--minutes", "0.25", "--sample-s", "1",
         "--endpoint", "standin", "--out", str(tmp_path), "--json"],
        capture_output=True, text=True, timeout=120, check=True,
    )
    r = json.loads(out.stdout)
    assert r["daemon_exit_code"] == 0 and r["failure"] is None
    assert r["samples"] >= 12 and len(r["series"]["rss_mb"]) == r["samples"]
    assert 30.0 < r["rss_mb"]["first"] <= r["rss_mb"]["max"] < 4000.0
    for key in ("rss_slope_mb_per_h", "rss_slope_mb_per_h_whole_run", "rss_slope_mb_per_h_last_third"):
        assert np.isfinite(r[key]), key
    # The recording grew while the teacher streamed, and the daemon took its samples.
    assert r["rrd_final_mb"] > 0.1 and r["rrd_mb_per_min"] > 0.0
    assert r["samples_accepted"] > 1000 and r["ticks"] > 500
    assert (tmp_path / "soak.png").stat().st_size > 1000


def test_slope_is_per_hour_and_a_single_spike_does_not_move_it():
    t = np.arange(0.0, 600.0, 5.0)
    line = 100.0 + t / 3600.0 * 12.0
    assert abs(slope_per_hour(t, line) - 12.0) < 1e-9
    spiked = line.copy()
    spiked[-1] += 50.0  # one sample caught mid-allocation: a least-squares fit would say ~+900 MB/h
    assert abs(slope_per_hour(t, spiked) - 12.0) < 0.5
