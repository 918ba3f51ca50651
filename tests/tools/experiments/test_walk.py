"""`mrmc experiment walk` at a tiny size, and its statistics on known samples."""

from __future__ import annotations

import io
import json
import re
from contextlib import redirect_stdout

import numpy as np
import pytest

from tools.cli import main as mrmc
from tools.experiments.walk import (
    CASES,
    ExperimentConfig,
    box_plot,
    box_plot_rows,
    case_stats,
    mann_whitney_tests,
    run_experiment,
    table_text,
)
from tools.jobs import JobRunner
from tools.result_cache import ResultCache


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
    # Where the workers' time went, by the episodes' own counters: PyBullet's substeps are the
    # largest part, and the parts together never exceed the time the workers were busy.
    use = json.loads((out / "workers_use.json").read_text())
    assert set(use["cost_s"]) == {"floor", "robot", "settle", "actuation", "physics", "sensors"}
    assert max(use["cost_share"], key=use["cost_share"].get) == "physics"
    assert sum(use["cost_share"].values()) <= 1.0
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


def _tiny(out, cache, **change):
    """A tiny walk experiment (one advice candidate, cases a and d) on a serial runner with ``cache``."""
    design = {"cases": ("a", "d"), "runs": 2, "max_seconds": 2.0, "advice_seeds": 1, "advice_seconds": 1.5,
              "advice_candidates": (("ScaleSwing", (0.8,)),), "workers": 1, "out": str(out)}
    cfg = ExperimentConfig(**{**design, **change})
    with JobRunner(cache=cache) as runner:
        return run_experiment(cfg, runner)


def _text(result):
    return json.dumps({k: v for k, v in result.items() if k != "wall_s"}, sort_keys=True)


def test_a_warm_rerun_gives_the_same_json_and_recomputes_only_what_changed(tmp_path):
    out = tmp_path / "exp"
    cold_cache, warm_cache, capped_cache = (ResultCache(out / "cache") for _ in range(3))
    cold = _tiny(out, cold_cache)
    cold_json = (out / "results.json").read_text()
    assert cold_cache.summary()["hits"] == 0 and cold_cache.summary()["misses"] == 2 + 4
    warm = _tiny(out, warm_cache)
    assert warm_cache.summary()["misses"] == 0 and warm_cache.summary()["hits"] == 2 + 4
    assert _text(warm) == _text(cold)  # as JSON: a NaN p-value equals itself there
    # Byte for byte but for the run's wall time.
    assert re.sub(r'"wall_s": [0-9.e-]+', "", (out / "results.json").read_text()) == \
        re.sub(r'"wall_s": [0-9.e-]+', "", cold_json)
    # Only the evaluation's cap changed: the advice search is served, the evaluation walks run.
    capped = _tiny(out, capped_cache, max_seconds=1.0)
    assert capped_cache.summary()["by_job"]["run_episode_job"] == {"hits": 2, "misses": 4}
    assert capped["advice"] == cold["advice"] and capped["cases"]["a"]["mean_time_s"] <= 1.0


def _policy_content(path):
    """A policy file's arrays (bytes) and its record but for the save time."""
    from robot_side.mc.correction import read_policy_meta

    with np.load(path) as z:
        arrays = {k: z[k].tobytes() for k in z.files if k != "meta"}
    meta = read_policy_meta(path)
    meta.pop("saved_utc")
    return arrays, json.dumps(meta, sort_keys=True)


def test_a_fit_is_a_cached_job_and_a_changed_fit_setting_refits_and_rewalks_only_its_case(tmp_path):
    out = tmp_path / "exp"
    change = {"cases": ("e",), "train_minutes": 0.2, "session_seconds": 6.0}
    cold_cache, warm_cache, wider_cache = (ResultCache(out / "cache") for _ in range(3))
    cold = _tiny(out, cold_cache, **change)
    by_job = cold_cache.summary()["by_job"]
    assert by_job["run_fit_job"] == {"hits": 0, "misses": 1}  # (e) only: (f) is not run
    fitted = _policy_content(cold["policies"]["e"])
    warm = _tiny(out, warm_cache, **change)
    assert warm_cache.summary()["misses"] == 0 and warm_cache.summary()["by_job"]["run_fit_job"]["hits"] == 1
    assert _text(warm) == _text(cold)
    # The served fit is saved again: the same policy (only the file's save time differs).
    assert _policy_content(warm["policies"]["e"]) == fitted
    # A wider kernel: the teaching and the advice are served, the fit and (e)'s walks run again.
    _tiny(out, wider_cache, **change, lwr_bandwidth=2.0)
    by_job = wider_cache.summary()["by_job"]
    assert by_job["run_fit_job"] == {"hits": 0, "misses": 1}
    assert by_job["run_teaching_job"]["misses"] == 0 and by_job["run_teaching_job"]["hits"] >= 2
    assert by_job["run_episode_job"] == {"hits": 2, "misses": 2}  # advice served; (e)'s evaluation walks rerun


def test_no_cache_runs_every_job_and_touches_no_cache(tmp_path):
    argv = ["experiment", "walk", "--cases", "a", "--runs", "1", "--max-seconds", "1", "--workers", "1", "--json"]
    with redirect_stdout(io.StringIO()):
        assert mrmc([*argv, "--out", str(tmp_path / "cached")]) == 0
        assert mrmc([*argv, "--out", str(tmp_path / "bypass"), "--no-cache"]) == 0
    assert len(list((tmp_path / "cached" / "cache").rglob("*.pkl"))) == 1
    assert json.loads((tmp_path / "cached" / "cache_use.json").read_text())["misses"] == 1
    assert not (tmp_path / "bypass" / "cache").exists() and not (tmp_path / "bypass" / "cache_use.json").exists()


def test_cache_and_no_cache_together_are_refused_in_one_line(tmp_path, caplog):
    rc = mrmc(["experiment", "walk", "--cache", str(tmp_path), "--no-cache", "--out", str(tmp_path)])
    assert rc == 2
    assert [r.getMessage() for r in caplog.records if r.levelname == "ERROR"] == ["--cache and --no-cache: choose one"]
    assert not list(tmp_path.iterdir()), "nothing written"


def test_the_cost_line_groups_the_builds_and_gives_the_rest():
    from tools.experiments.walk import cost_share_text

    share = {"physics": 0.8, "floor": 0.05, "robot": 0.01, "settle": 0.04, "sensors": 0.03}
    assert cost_share_text(share) == "physics 80.0 %, builds 10.0 %, actuation 0.0 %, sensors 3.0 %, the rest 7.0 %"
    # Parts that add up past the busy time (a clock's rounding) leave no negative rest.
    assert cost_share_text({"physics": 1.01}).endswith("the rest 0.0 %")
