"""``mrmc bench policy``: the JSON it prints and the per-query budgets of issue 4."""

import json

from tools.bench.policy import run_bench
from tools.cli import main as mrmc


def test_bench_budgets_with_25000_points():
    r = run_bench(n_points=25_000, queries=300, repeats=2)
    assert r["n_points"] == 25_000
    assert r["lwr_us"]["p50"] <= 1000.0   # LWR query p50 <= 1 ms
    assert r["nf_us"]["p50"] <= 20.0      # normal-fit query p50 <= 20 us
    assert r["linear_us"]["p50"] > 0 and r["lwr_us"]["p99"] >= r["lwr_us"]["p50"]
    assert r["fit_s"]["lwr"] < 10.0 and r["fit_s"]["nf"] < 10.0


def test_cli_prints_one_json_object(capsys):
    assert mrmc(["bench", "policy", "--points", "2000", "--queries", "50", "--repeats", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"n_points", "lwr_us", "nf_us", "linear_us"} and out["n_points"] == 2000
    assert set(out["lwr_us"]) == {"p50", "p99"}
