"""`mrmc bench fleet` at a tiny size: a real router, two real daemons and their real 1 kHz
teachers as clients, on loopback; with the certificates and access control of `mrmc keys init
--router`, a teacher's samples for another robot never reach it, and over plain TCP they do."""

from __future__ import annotations

import pytest

from tools.bench.fleet import CROSS_ID, TEACHER_ID, parse_sizes, run_team, tables, summarise


def _stream_whole(r: dict) -> None:
    # Every sample after the first that arrived; a sample is lost only at the very start (sent
    # before the router knew of a subscriber), and few of them.
    assert r["missing_after_first"] == 0, r
    assert r["received"] == r["sent"] - r["first_sequence"] and r["first_sequence"] <= 50, r


def test_secured_team_each_teacher_corrects_only_its_own_robot():
    result = run_team(2, seconds=2.0, secured=True)
    assert result["secured"] and result["router"] in ("mrmc", "zenohd")
    for i, r in enumerate(result["per_robot"], 1):
        assert r["teacher_exit_code"] == 0 and r["daemon_exit_code"] == 0, r
        _stream_whole(r)
        assert r["intervening_ticks"] > 0, r           # the robot was corrected ...
        assert r["wrong_teacher_ticks"] == 0, r        # ... by its own teacher only
        assert r["lease_holders"] == [TEACHER_ID + i], r
        assert r["latency_ms"]["p50"] is not None and r["latency_ms"]["p50"] > 0
    cross = result["cross"]
    # Teacher1's certificate streaming to nao2: refused at the router, so nao2 never even names it.
    assert cross["sent"] > 100, cross  # (a starved machine's teachers fall short of 1 kHz)
    assert cross["through_router"] == 0 and cross["robot_mentions_it"] == 0 and cross["applied_ticks"] == 0, cross
    assert result["router_cpu_s"] > 0
    assert "cross teacher" in tables({"router": "mrmc", "secured": True, "endpoint": "standin", "seconds": 2.0,
                                      "rate_hz": 1000.0, "repeats": 1, "teams": [summarise([result])]})


def test_over_plain_tcp_the_cross_teachers_samples_reach_the_robot():
    result = run_team(2, seconds=2.0, secured=False, cross_teacher=True)
    cross = result["cross"]
    assert cross["sent"] > 100 and cross["through_router"] == cross["sent"], cross
    assert cross["robot_mentions_it"] > 0, cross
    nao2 = result["per_robot"][1]
    # Whether it also took nao2's lease depends on who came first; the robot heard it either way.
    assert CROSS_ID in nao2["lease_holders"] or cross["robot_refused_not_lease_holder"] > 0, (nao2, cross)


@pytest.mark.parametrize("text", ["", "0", "1,x", "17", "1,,2", "1,"])
def test_team_sizes_are_checked(text):
    with pytest.raises(ValueError, match="--robots"):
        parse_sizes(text)
    assert parse_sizes("1,2,4") == [1, 2, 4]


def test_bad_options_are_one_line_and_exit_2(capsys):
    from tools.cli import main

    assert main(["bench", "fleet", "--robots", "2,0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["mrmc bench fleet: --robots '2,0': each team size must be in 1..16"]
