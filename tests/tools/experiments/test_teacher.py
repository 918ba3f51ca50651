"""`mrmc experiment teacher` at a tiny size, its paired statistics, and its input checks."""

from __future__ import annotations

import io
import json
from contextlib import redirect_stdout

import numpy as np
import pytest

from tools.cli import main as mrmc
from tools.experiments.teacher import (
    _parse_uncertainty,
    _parse_variant,
    paired_difference,
)


def test_paired_difference_finds_a_consistent_gain_and_not_noise():
    rng = np.random.default_rng(1)
    base = rng.uniform(1.0, 4.0, 20)
    gain = paired_difference(base + 0.5 + rng.normal(0, 0.05, 20), base)
    assert gain["significant"] and gain["wins"] == 20 and gain["mean_m"] == pytest.approx(0.5, abs=0.05)
    noise = paired_difference(base + rng.normal(0, 0.5, 20) - 0.2, base)
    assert not noise["significant"] and noise["wins"] + noise["losses"] == 20
    assert len(noise["per_seed_m"]) == 20


def test_bad_variants_and_uncertainty_fail_before_any_run():
    with pytest.raises(ValueError, match=r"\[walk_teacher\] unknown key 'reaction_delay'"):
        _parse_variant('x={"reaction_delay": 0}')
    with pytest.raises(ValueError, match="NAME=JSON"):
        _parse_variant('{"space": "task"}')
    with pytest.raises(ValueError, match="allowed"):
        _parse_variant('bad={"space": "wing"}')
    assert _parse_variant('task={"space": "task"}') == ("task", {"space": "task"})
    with pytest.raises(ValueError, match="unknown uncertainty keys"):
        _parse_uncertainty('{"level": "default", "pushes": 0}')
    assert _parse_uncertainty('{"level": "default", "push_impulse_ns": 0}')["push_impulse_ns"] == 0


def test_tiny_probe_walks_the_same_seeds_and_writes_the_plot(tmp_path):
    buf = io.StringIO()
    with redirect_stdout(buf):
        rc = mrmc(["experiment", "teacher", "--runs", "2", "--seed", "3", "--max-seconds", "4",
                   "--variant", 'task={"space": "task", "start_delay_s": 0.1, "intervene_roll_rad": 0.001}',
                   "--out", str(tmp_path), "--json"])
    assert rc == 0
    out = json.loads(buf.getvalue())
    assert out["seeds"] == [3, 4] and len(out["open_loop"]["distances_m"]) == 2
    v = out["variants"]["task"]
    # The teacher intervened (threshold below the walk's sway) and its differences pair by seed.
    assert v["intervening_share"] > 0.2
    expected = np.array(v["distances_m"]) - np.array(out["open_loop"]["distances_m"])
    assert np.allclose(v["difference_m"]["per_seed_m"], expected)
    assert (tmp_path / "teacher_differences.png").stat().st_size > 5000
    assert json.loads((tmp_path / "results.json").read_text())["seeds"] == [3, 4]
