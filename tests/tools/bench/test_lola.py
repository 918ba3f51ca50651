"""`mrmc bench lola`: the real daemon and bridge against the simulated LoLA, measured from LoLA's side."""

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]


def test_bench_lola_reports_answer_latency_and_a_plot(tmp_path):
    plot = tmp_path / "lola.png"
    proc = subprocess.run([sys.executable, "-m", "tools.cli", "bench", "lola", "--seconds", "3", "--json",
                           "--plot", str(plot)], cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)),
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout)
    assert result["answers"] > 150 and result["daemon"]["ticks"] == 150
    assert 0.0 < result["answer_ms"]["p50"] <= result["answer_ms"]["p99"] < 12.0
    assert result["missed_answers"] == 0 and result["wrong_maps"] == 0
    assert result["link_us"]["write_targets"]["p50"] < 100.0
    assert plot.stat().st_size > 10_000


def test_bench_lola_refuses_a_bad_duration():
    proc = subprocess.run([sys.executable, "-m", "tools.cli", "bench", "lola", "--seconds", "0"], cwd=REPO,
                          env=dict(os.environ, PYTHONPATH=str(REPO)), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.strip().splitlines()[-1].startswith("mrmc bench lola: --seconds 0")
