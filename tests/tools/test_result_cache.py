"""tools.result_cache: keys that change with every input and with the code, entries that are
checked before they are trusted."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tools import result_cache
from tools.result_cache import ResultCache, UnkeyableJob, cacheable, canonical_digest, code_version, job_key


@dataclasses.dataclass(frozen=True)
class _Job:
    seed: int
    cap_s: float
    arrays: dict
    provenance: dict = dataclasses.field(default_factory=dict)


@cacheable("tools/result_cache.py")
def _double(job: _Job) -> float:
    return 2.0 * job.seed


def _job(**change) -> _Job:
    base = {"seed": 3, "cap_s": 150.0, "arrays": {"a": np.arange(4.0), "b": np.eye(2)}}
    return _Job(**{**base, **change})


def test_equal_jobs_share_a_key_and_every_changed_input_gets_another():
    key = job_key(_double, _job())
    assert key == job_key(_double, _job()) and len(key) == 64
    # Who made a cycle or a policy, and when, is not what a job computes.
    assert job_key(_double, _job(provenance={"saved_utc": "2026-12-23T23:00:00Z"})) == key
    # Dict order is not content.
    assert job_key(_double, _job(arrays={"b": np.eye(2), "a": np.arange(4.0)})) == key
    changed = [_job(seed=4), _job(cap_s=149.0), _job(cap_s=150.0 + 1e-12),
               _job(arrays={"a": np.arange(4.0) + [0, 0, 0, 1e-15], "b": np.eye(2)}),
               _job(arrays={"a": np.arange(4.0).astype(np.float32), "b": np.eye(2)}),
               _job(arrays={"a": np.arange(4.0).reshape(2, 2), "b": np.eye(2)})]
    keys = {job_key(_double, j) for j in changed}
    assert key not in keys and len(keys) == len(changed)
    assert canonical_digest(0.0) != canonical_digest(-0.0) != canonical_digest(0)
    assert canonical_digest((1, 2)) != canonical_digest([1, 2])


def test_a_key_is_the_same_in_another_process_whatever_its_hash_seed():
    code = ("from tests.tools.test_result_cache import _double, _job; from tools.result_cache import job_key, "
            "canonical_digest; print(job_key(_double, _job()), canonical_digest({'x', 'y', 'z'}).hex())")
    outs = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env={**os.environ, "PYTHONHASHSEED": seed}).stdout for seed in ("1", "2")}
    assert len(outs) == 1 and outs.pop().split()[0] == job_key(_double, _job())


def test_a_job_that_cannot_be_encoded_is_run_uncached():
    assert job_key(_double, lambda: 0) is None
    assert job_key(abs, 3) is None  # not declared cacheable
    with pytest.raises(UnkeyableJob):
        canonical_digest(iter([]))  # an iterator: no fields to encode


def test_the_code_version_changes_with_a_declared_file_and_only_with_one(tmp_path, monkeypatch):
    monkeypatch.setattr(result_cache, "REPO", tmp_path)
    code_version.cache_clear()
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "a.py").write_text("X = 1\n")
    (tmp_path / "other.py").write_text("Y = 1\n")
    try:
        v1 = code_version(("pkg",))
        (tmp_path / "other.py").write_text("Y = 2\n")
        (tmp_path / "pkg" / "__pycache__").mkdir()
        (tmp_path / "pkg" / "__pycache__" / "a.cpython-311.pyc").write_bytes(b"\0")
        code_version.cache_clear()
        assert code_version(("pkg",)) == v1
        (tmp_path / "pkg" / "a.py").write_text("X = 2\n")
        code_version.cache_clear()
        assert code_version(("pkg",)) != v1
        with pytest.raises(FileNotFoundError, match="missing"):
            code_version(("missing",))
    finally:
        code_version.cache_clear()


def test_a_damaged_or_partial_entry_is_a_miss_and_is_removed(tmp_path):
    cache = ResultCache(tmp_path)
    cache.put("ab" * 32, {"distance_m": 1.5, "sensors": np.ones((3, 7))})
    hit, value = cache.get("ab" * 32)
    assert hit and value["distance_m"] == 1.5 and value["sensors"].shape == (3, 7)
    path = next(tmp_path.rglob("*.pkl"))
    data = path.read_bytes()
    for damaged in (data[: len(data) // 2], data[:-1] + bytes([data[-1] ^ 1]), b"", b"junk" + data):
        path.write_bytes(damaged)
        assert cache.get("ab" * 32) == (False, None)
        assert not path.exists()
    assert cache.corrupt == 4 and cache.summary()["hits"] == 1 and cache.summary()["misses"] == 4
    assert not list(tmp_path.rglob(".partial-*")), "no temporary file is left behind"


def test_the_walk_jobs_declare_every_project_module_they_import(tmp_path):
    """The code version of the walk jobs covers the code they run: one episode, teaching sessions
    and the fits of their logs in a fresh interpreter import nothing of the project outside WALK_CODE."""
    script = """
import json, sys
from robot_side.walk.cycle import default_cycle_path, load_cycle
from sim_bridge.walk_uncertainty import resolve_uncertainty
from tools.experiments.walk_jobs import (EpisodeJob, FitJob, TeachingJob, run_episode_job, run_fit_job,
                                         run_teaching_job)
from robot_side.walk.policies import hand_tuned_linear
cycle, world = load_cycle(default_cycle_path()), resolve_uncertainty("servo")
run_episode_job(EpisodeJob(key="e", seed=1, cycle=cycle, world=world, max_seconds=0.5, policy=hand_tuned_linear(),
                           gate="every_nth", record_sensors=True))
from tools.logs.selection import select
for space, case in (("task", "e"), ("joint", "c")):
    log = run_teaching_job(TeachingJob(key="t", seed=1, cycle=cycle, world=world, space=space, max_seconds=4.0))["log"]
    demo = log.slice(select(log, cycle).mask)
    assert run_fit_job(FitJob(key="f", case=case, demo=demo, cycle_length=cycle.length))["points"] == len(demo) > 0
print(json.dumps(sorted({m.__file__ for m in list(sys.modules.values()) if getattr(m, "__file__", None)})))
"""
    repo = Path(result_cache.REPO)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=repo, check=True,
                          env={**os.environ, "SDL_VIDEODRIVER": "dummy"})
    # The project's own modules: its four packages (a virtual environment inside the checkout,
    # as the quick start makes one, holds other people's code).
    ours = [Path(f).resolve().relative_to(repo) for f in json.loads(done.stdout.splitlines()[-1])
            if Path(f).resolve().is_relative_to(repo)
            and Path(f).resolve().relative_to(repo).parts[0] in ("robot_side", "sim_bridge", "teleop", "tools")]
    from tools.experiments.walk_jobs import WALK_CODE

    assert len(ours) > 20
    # The cache's own module decides where a result is kept, never what it is.
    declared = (*WALK_CODE, "tools/result_cache.py")
    outside = [str(p) for p in ours if not any(p == Path(c) or Path(c) in p.parents for c in declared)]
    assert not outside, f"imported by the walk jobs but not in WALK_CODE: {outside}"


def test_a_walk_that_fell_is_the_same_walk_under_any_cap_it_fell_within_and_is_served_so(tmp_path):
    from robot_side.walk.cycle import default_cycle_path, load_cycle
    from sim_bridge.walk_uncertainty import resolve_uncertainty
    from tools.experiments.walk_jobs import EpisodeJob, run_episode_job
    from tools.jobs import JobRunner

    # Hard pushes every half second: seed 0 falls in under a second.
    world = resolve_uncertainty({"level": "pushes", "push_impulse_ns": 20.0, "push_mean_interval_s": 0.5})
    job = EpisodeJob(key="fall", seed=0, cycle=load_cycle(default_cycle_path()), world=world, max_seconds=3.0,
                     record_sensors=True)
    first = run_episode_job(job)
    assert first["fell"] and first["time_s"] < 2.0
    fell_at = first["time_s"]

    def same(a, b):
        # wall_s and cost_s are the wall clock's, not the walk's.
        return all(np.array_equal(a[k], b[k]) for k in a if k not in ("wall_s", "cost_s")) and set(a) == set(b)

    # The cap only stops a walk: under a cap it fell within, the same walk to the last number.
    assert same(run_episode_job(dataclasses.replace(job, max_seconds=fell_at)), first)
    cache = ResultCache(tmp_path)
    with JobRunner(cache=cache) as runner:
        runner.map(run_episode_job, [job], "cold")
        longer = runner.map(run_episode_job, [dataclasses.replace(job, max_seconds=60.0)], "longer cap")[0]
        assert cache.summary()["by_job"]["run_episode_job"] == {"hits": 1, "misses": 1}
        assert same(longer, first)
        # A cap before the fall is another walk: it runs, to its cap.
        shorter = runner.map(run_episode_job, [dataclasses.replace(job, max_seconds=fell_at - 0.1)], "shorter")[0]
    assert cache.summary()["by_job"]["run_episode_job"] == {"hits": 1, "misses": 2}
    assert not shorter["fell"] and shorter["capped"] and shorter["time_s"] == pytest.approx(fell_at - 0.1)
