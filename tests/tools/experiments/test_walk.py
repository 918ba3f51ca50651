"""`mrmc experiment walk` at a tiny size, and its statistics on known samples."""

from __future__ import annotations

import io
import json
from contextlib import redirect_stdout

import numpy as np
import pytest

from tools.cli import main as mrmc
from tools.experiments.walk import (
    CASES,
    box_plot,
    box_plot_rows,
    case_stats,
    mann_whitney_tests,
    table_text,
)


def _fake(distances, fell=True):
    return [{"seed": i, "distance_m": d, "fell": fell, "time_s": 10.0, "capped": not fell, "applied_ticks": 0}
            for i, d in enumerate(distances)]


def test_statistics_find_a_real_difference_and_not_a_fake_one():
    rng = np.random.default_rng(0)
    base = rng.uniform(1.0, 2.0, 20)
    cases = {c: case_stats(_fake(base + rng.normal(0, 0.01, 20))) for c in CASES}
    cases["e"] = case_stats(_fake(base + 3.0))
    tests = mann_whitney_tests(cases)
    assert tests["e>a"]["significant"] and tests["e>a"]["p"] < 1e-4
    assert not tests["b>a"]["significant"]
    assert set(tests) >= {"b>a", "c>a", "d>a", "e>a", "e>d", "c>b"}
    s = cases["e"]
    assert s["mean_m"] == pytest.approx(float(np.mean(base + 3.0)))
    assert s["max_m"] == pytest.approx(float(np.max(base + 3.0)))
    assert s["fall_fraction"] == 1.0 and s["capped_runs"] == 0
    text = table_text(cases, tests)
    assert "(e)" in text and "not significant" in text and "significant" in text


def test_tiny_experiment_prints_the_json_shape_and_writes_the_plot(tmp_path):
    out = tmp_path / "exp"
    buf = io.StringIO()
    with redirect_stdout(buf):
        rc = mrmc(["experiment", "walk", "--runs", "1", "--max-seconds", "5", "--train-minutes", "0.2",
                   "--advice-seeds", "1", "--advice-seconds", "3", "--session-seconds", "6",
                   "--workers", "2", "--out", str(out), "--json"])
    assert rc == 0
    lines = [ln for ln in buf.getvalue().splitlines() if ln.strip()]
    assert len(lines) == 1, "exactly one JSON object on stdout"
    result = json.loads(lines[0])
    assert set(result["cases"]) == set(CASES)
    for c in CASES:
        case = result["cases"][c]
        assert len(case["distances_m"]) == 1
        assert isinstance(case["mean_m"], float) and isinstance(case["max_m"], float)
        assert case["max_m"] == pytest.approx(max(case["distances_m"]))
    assert "e>a" in result["tests"] and "p" in result["tests"]["e>a"]
    png = out / "fig4_17.png"
    assert png.exists() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "results.json").exists()
    training = result["training"]
    assert training["joint"]["ticks"] > 0 and training["task"]["ticks"] > 0
    assert training["joint"]["intervening_ticks"] > 0
    # Disjoint seeds: evaluation vs teaching vs advice search.
    assert not set(result["evaluation_seeds"]) & set(result["advice"]["training_seeds"])
    assert result["training"]["joint"]["first_seed"] not in result["evaluation_seeds"]


def test_the_box_plot_draws_only_the_cases_that_ran(tmp_path):
    cases = {c: {**case_stats(_fake([1.0, 2.0])), "ran": c in "ab"} for c in CASES}
    assert box_plot_rows(cases) == ["b", "a"]
    png = box_plot(cases, tmp_path / "ab.png", title="a and b")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_validation_seed_never_equals_an_evaluation_seed():
    from dataclasses import replace

    from tools.experiments.walk import SEED_RANGE, SEED_TABLE, ExperimentConfig, evaluation_seeds

    starts = sorted(SEED_TABLE.values())
    assert all(b - a >= SEED_RANGE for a, b in zip(starts, starts[1:])), "every range is SEED_RANGE wide"
    for seed in (0, 7, 1000):
        for runs in (1, 20, SEED_RANGE):
            cfg = ExperimentConfig(seed=seed, runs=runs)
            held_out, validation = evaluation_seeds(cfg), evaluation_seeds(replace(cfg, validation=True))
            assert len(held_out) == len(validation) == runs
            assert not set(held_out) & set(validation)
    with pytest.raises(ValueError, match="runs"):
        evaluation_seeds(ExperimentConfig(runs=SEED_RANGE + 1))


def test_more_runs_than_a_seed_range_is_refused_in_one_line(capsys):
    assert mrmc(["experiment", "walk", "--runs", "10001"]) == 2
    assert mrmc(["experiment", "walk", "--teacher", '{"no_such_key": 1}']) == 2


def _walk(out, *extra):
    buf = io.StringIO()
    with redirect_stdout(buf):
        rc = mrmc(["experiment", "walk", "--cases", "ad", "--runs", "2", "--max-seconds", "3", "--advice-seeds", "1",
                   "--advice-seconds", "2", "--workers", "2", "--out", str(out), "--json", *extra])
    assert rc == 0
    return json.loads(buf.getvalue())


def test_a_warm_rerun_gives_the_same_json_and_recomputes_only_what_changed(tmp_path):
    out = tmp_path / "exp"
    cold = _walk(out)
    assert json.loads((out / "cache_use.json").read_text())["hits"] == 0
    warm = _walk(out)
    use = json.loads((out / "cache_use.json").read_text())
    assert use["misses"] == 0 and use["hits"] == 2 * 7 + 2 * 2  # 7 advice cycles x 1 seed, 2 cases x 2 runs
    assert {k: v for k, v in warm.items() if k != "wall_s"} == {k: v for k, v in cold.items() if k != "wall_s"}
    # Only the evaluation's cap changed: the advice search is served, the evaluation walks run.
    _walk(out, "--max-seconds", "2.5")
    use = json.loads((out / "cache_use.json").read_text())
    assert use["by_job"]["run_episode_job"] == {"hits": 7, "misses": 4}
    # --no-cache: every job runs, nothing is read or written.
    entries = sorted(p.name for p in (out / "cache").rglob("*.pkl"))
    (out / "cache_use.json").unlink()
    assert _walk(out, "--no-cache")["cases"] == cold["cases"]
    assert sorted(p.name for p in (out / "cache").rglob("*.pkl")) == entries
    assert not (out / "cache_use.json").exists()


def test_cache_and_no_cache_together_are_refused_in_one_line(tmp_path, caplog):
    rc = mrmc(["experiment", "walk", "--cache", str(tmp_path), "--no-cache", "--out", str(tmp_path)])
    assert rc == 2
    assert [r.getMessage() for r in caplog.records if r.levelname == "ERROR"] == ["--cache and --no-cache: choose one"]
    assert not list(tmp_path.iterdir()), "nothing written"
