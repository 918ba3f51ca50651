"""``mrmc bench sim``: the walk against its physics floor, and the tick's cost by part."""

import json

import pytest

from tools.cli import main as mrmc


def test_cli_reports_floor_ratio_and_shares(capsys, tmp_path):
    plot = tmp_path / "tick.png"
    assert mrmc(["bench", "sim", "--seconds", "1", "--plot", str(plot), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert plot.stat().st_size > 0 and r["plot"] == str(plot)
    assert r["sim_seconds"] == pytest.approx(1.0)
    # The floor replays the walk's own motor commands: the same physics to the last bit.
    assert r["floor_repeats_walk"] is True
    assert r["physics_floor_rtf"] > 0 and r["rtf"] > 0 and r["standing_rtf"] > 0
    # The walk does everything the floor does and more (its ratio is a share of the tick).
    assert 0.0 < r["rtf_vs_floor"] <= 1.05
    assert r["rtf_vs_floor"] == pytest.approx(r["rtf"] / r["physics_floor_rtf"])
    assert r["rtf_logging_vs_floor"] == pytest.approx(r["rtf_logging"] / r["physics_floor_rtf"])
    assert r["worlds"] == ["control", "floor", "standing", "logging", "no_uncertainty"]
    t, share = r["tick_us"], r["share_of_physics"]
    assert set(share) == {"actuation", "sensors", "load", "uncertainty", "logging"}
    for part in ("physics", "actuation", "sensors", "logging"):
        assert t[part] > 0.0, part
    # The parts the endpoint counts fit in the walk's tick; physics is most of it.
    tick_us = 1e6 * r["wall_seconds"] / 50
    assert t["physics"] + t["actuation"] + t["sensors"] <= tick_us * 1.001
    assert t["physics"] > t["actuation"] and t["physics"] > t["sensors"]
    for part, value in share.items():
        assert value == pytest.approx(t[part] / r["floor_tick_us"]), part
    # An episode's build, by part: each takes time (the settle is 25 ticks of physics), and the
    # median of the totals lies within the parts' medians' reach.
    b = r["build_ms"]
    assert set(b) == {"floor", "robot", "settle", "total"}
    assert all(b[part] > 0.0 for part in ("floor", "robot", "settle"))
    assert b["settle"] > 25 * 5 * r["step_us_p50"] / 1e3 * 0.5
    assert max(b["floor"], b["robot"], b["settle"]) < b["total"] < 3 * (b["floor"] + b["robot"] + b["settle"])


def test_no_uncertainty_world_costs_nothing_extra(capsys):
    assert mrmc(["bench", "sim", "--seconds", "0.5", "--uncertainty", "none", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["floor_repeats_walk"] is True
    assert "no_uncertainty" not in r["worlds"] and r["tick_us"]["uncertainty"] == 0.0


@pytest.mark.parametrize("argv", [["--physics-hz", "123"], ["--solver-iterations", "0"], ["--seconds", "0"],
                                  ["--seconds", "-1"], ["--seconds", "nan"]])
def test_bad_physics_settings_are_one_line_and_exit_2(capsys, argv):
    assert mrmc(["bench", "sim", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mrmc bench sim: ") and "Traceback" not in err[0]
