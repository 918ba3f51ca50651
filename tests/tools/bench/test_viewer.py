"""`mrmc bench viewer` at a tiny size: a real headless Rerun receiver gets the tick frames of a
live session, and --spawn without a display says so in one line. The wall-time cost is the
command's figure (medians of repeats); one 2 s run of each is process-start noise (a 1.16 s
difference was seen in CI), so here it is only checked to be reported."""

import math

from tools.bench.viewer import run


def test_live_receiver_gets_the_frames_and_the_bench_reports_the_cost():
    result = run(seconds=2.0, repeats=1)
    r = result["runs"][0]
    assert r["ticks"] == 100
    assert result["received_share_min"] >= 0.98, r
    assert result["spawn_warning_lines_max"] == 1 and "no display" in r["spawn_warning"]
    assert math.isfinite(result["live_minus_file_s_median"]) and math.isfinite(result["spawn_minus_file_s_median"])
