"""The behaviour fingerprint: what it keeps, what it drops, and that a changed bit is found."""

import json

from tools.bench.behaviour_check import _clean, _common, compare, main


def _fingerprint(output, timing_dependent=()):
    return {"checks": {"walk": {"output": output, "timing_dependent": list(timing_dependent)}}}


def test_clean_drops_wall_clock_and_paths_but_keeps_behaviour():
    raw = {"distance_m": 1.25, "tick_work_ms": {"p50": 3.0}, "duration_s": 9.9, "rrd": "/tmp/x/a.rrd",
           "runs": [{"seed": 1, "time_s": 12.74, "wall_s": 5.0}], "note": "saved in /tmp/x/plot.png"}
    assert _clean(raw, "/tmp/x") == {"distance_m": 1.25, "runs": [{"seed": 1, "time_s": 12.74}],
                                     "note": "saved in <out>/plot.png"}


def test_two_runs_keep_only_what_repeats():
    kept, varying = _common({"ticks": 1000, "intake": {"arrived": 20010, "rejected": 0}},
                            {"ticks": 1000, "intake": {"arrived": 19987, "rejected": 0}})
    assert kept == {"ticks": 1000, "intake": {"rejected": 0}}
    assert varying == ["intake.arrived"]


def test_compare_finds_the_last_bit_of_a_float(tmp_path, capsys):
    a = _fingerprint({"mean_distance_m": 1.0926612744418283, "runs": [1, 2]})
    b = _fingerprint({"mean_distance_m": 1.0926612744418285, "runs": [1, 2]})
    report = compare(a, b)
    assert not report["walk"]["identical"]
    assert report["walk"]["differences"][0].startswith(".mean_distance_m")
    assert compare(a, a)["walk"]["identical"]
    # Entries one side found timing-dependent are not held against the other.
    c = _fingerprint({"mean_distance_m": 1.0926612744418285, "runs": [1, 2]}, ["mean_distance_m"])
    assert compare(a, c)["walk"]["identical"]
    pa, pb = tmp_path / "a.json", tmp_path / "b.json"
    pa.write_text(json.dumps(a))
    pb.write_text(json.dumps(b))
    assert main(["compare", str(pa), str(pa)]) == 0
    assert main(["compare", str(pa), str(pb)]) == 1
    assert "DIFFERS" in capsys.readouterr().out
    pb.write_text("{not json")
    assert main(["compare", str(pa), str(pb)]) == 2


def test_compare_ignores_the_checkout_path_and_decision_timings():
    a = {"repo": "/work/a", "checks": {"x": {"output": {"cycle": "/work/a/robot_side/walk/c.npz",
                                                          "cost_us": {"M": 12.0}, "success": 0.5},
                                              "timing_dependent": []}}}
    b = {"repo": "/work/b", "checks": {"x": {"output": {"cycle": "/work/b/robot_side/walk/c.npz",
                                                          "cost_us": {"M": 14.0}, "success": 0.5},
                                              "timing_dependent": []}}}
    assert compare(a, b)["x"]["identical"]
    b["checks"]["x"]["output"]["success"] = 0.75
    assert not compare(a, b)["x"]["identical"]
