"""`mrmc bench viewer` at a tiny size: a real headless Rerun receiver gets the tick frames of a
live session, and neither --rerun-url nor --spawn without a display slows the run."""

from tools.bench_viewer import run


def test_live_receiver_gets_the_frames_and_costs_under_a_second():
    result = run(seconds=2.0, repeats=1)
    r = result["runs"][0]
    assert r["ticks"] == 100
    assert result["received_share_min"] >= 0.98, r
    assert result["spawn_warning_lines_max"] == 1 and "no display" in r["spawn_warning"]
    # Each run is its own process; the budget is the issue's: within 1 s of the file-only run.
    assert result["live_minus_file_s_median"] < 1.0, result
    assert result["spawn_minus_file_s_median"] < 1.0, result
