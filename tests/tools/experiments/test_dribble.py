"""``mrmc experiment dribble`` at a tiny size: the JSON shape, the table and the plots."""

import json

from tools.cli import main as mrmc_main


def test_experiment_dribble_json_and_plots(tmp_path, capsys):
    out = tmp_path / "out"
    rc = mrmc_main(["experiment", "dribble", "--trials", "2", "--train-trials", "1", "--seed", "3",
                    "--out", str(out), "--json"])
    assert rc == 0
    captured = capsys.readouterr()
    obj = json.loads(captured.out)  # exactly one JSON object on stdout
    assert "evaluation" in captured.err and "case1" in captured.err
    assert obj["experiment"] == "dribble" and obj["config"]["trials"] == 2
    assert set(obj["cases"]) == {"case1", "case2", "case3"}
    for case in obj["cases"].values():
        for cond in ("m", "mc"):
            s = case[cond]
            assert s["trials"] == 2
            assert s["scored"] + sum(s["failures"].values()) == 2
            assert set(s["failures"]) == {"out", "missed", "own_goal", "timeout"}
            assert len(s["time_s"]["values"]) == s["scored"]
        assert {"time_p", "time_mannwhitney_u", "success_fisher_p", "time_significant"} <= set(case["test"])
    assert obj["database"]["action"] + obj["database"]["direction"] >= 1
    assert sum(t["trials"] for t in obj["training"].values()) == 3
    assert len(obj["plots"]) == 3
    for p in obj["plots"]:
        with open(p, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    assert json.loads((out / "dribble_results.json").read_text())["cases"].keys() == obj["cases"].keys()
    assert (out / "dribble_corrections.mrmcdemo").exists()


def test_experiment_dribble_rejects_bad_arguments(capsys):
    assert mrmc_main(["experiment", "dribble", "--trials", "0"]) == 2
    assert mrmc_main(["experiment", "dribble", "--uncertainty", "extreme"]) == 2
    assert "extreme" in capsys.readouterr().err
