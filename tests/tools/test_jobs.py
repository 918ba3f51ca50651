"""tools.jobs: one job runner for every experiment -- same results in job order wherever they run; one Ctrl-C
stops it all within 2 s with the finished runs printed and saved."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from tools.jobs import Interrupted, JobRunner, Node, graph_order, parse_cluster, prefixed, run_graph
from tools.result_cache import Cap, ResultCache, cacheable

JOBS = [7, -3, 0, 12, -5, 4, -1, 9]


@cacheable("tools/jobs.py")
def _logged_square(job: tuple[int, str]) -> dict:
    """n squared; each run appends a line to the job's log file (how a test sees what ran)."""
    n, log_file = job
    with open(log_file, "a") as f:
        f.write(f"{n}\n")
    return {"n": n, "square": n * n}


@cacheable("tools/jobs.py")
def _costed(job: tuple[int, float]) -> dict:
    """A job that reports where its time went: ``seconds`` of "physics" and a tenth of it of "sensors"."""
    n, seconds = job
    time.sleep(0.01)
    return {"n": n, "cost_s": {"physics": seconds, "sensors": seconds / 10}}


@dataclasses.dataclass(frozen=True)
class _Walk:
    """A stand-in walk: it "falls" at ``falls_at_s`` unless its cap comes first."""

    falls_at_s: float
    max_seconds: float
    log_file: str


@cacheable("tools/jobs.py", cap=Cap("max_seconds", lambda r: r["time_s"] if r["fell"] else None))
def _logged_walk(job: _Walk) -> dict:
    with open(job.log_file, "a") as f:
        f.write(f"{job.falls_at_s} {job.max_seconds}\n")
    fell = job.falls_at_s <= job.max_seconds
    return {"fell": fell, "time_s": job.falls_at_s if fell else job.max_seconds}


def _spans(job: tuple[str, float]) -> tuple[str, float, float]:
    """(label, start, end) of a short wait, in wall-clock seconds."""
    label, seconds = job
    t0 = time.time()
    time.sleep(seconds)
    return label, t0, time.time()


@pytest.mark.parametrize("where", [{"workers": 1}, {"workers": 2}, {"cluster": "local:2"}],
                         ids=["serial", "pool", "dask-local"])
def test_results_come_back_in_job_order_wherever_they_run(where):
    with JobRunner(**where) as runner:
        got = runner.map(abs, JOBS, "abs")
        again = runner.map(str, JOBS, "str")  # a second stage on the same workers
    assert got == [abs(j) for j in JOBS] and again == [str(j) for j in JOBS]
    assert [job for job, _ in runner.finished["abs"]] == JOBS


def test_cluster_addresses_are_checked():
    assert parse_cluster("tcp://lab1:8786") == "tcp://lab1:8786"
    assert parse_cluster("local:3") == "local:3"
    assert parse_cluster(None) is None
    for bad in ("lab1:8786", "tcp://lab1", "local:0", "local:x", "udp://h:1"):
        with pytest.raises(ValueError, match="expected tcp://"):
            parse_cluster(bad)
    with pytest.raises(ValueError, match="--workers"):
        JobRunner(workers=0)


def test_interrupted_keeps_the_finished_runs_per_stage():
    stop = Interrupted("b", {"a": [(1, "x"), (2, "y")], "b": [(5, "z")]})
    assert stop.results("a") == ["x", "y"] and stop.results() == ["x", "y", "z"] and stop.results("c") == []
    assert "3 finished runs" in str(stop)


def test_one_ctrl_c_stops_the_walk_experiment_within_2_s(tmp_path, ctrl_c):
    out = tmp_path / "walk"
    cmd = [sys.executable, "-m", "tools.cli", "experiment", "walk", "--workers", "2", "--cases", "a", "--runs", "6",
           "--max-seconds", "20", "--out", str(out)]
    # Its own process group, signalled as a terminal's Ctrl-C is: the driver and its workers at once.
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    seen = []
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            if not line:
                break
            seen.append(line)
            # The experiment's one bar: its 6 evaluation runs (no learning with case a alone).
            if re.search(r"experiment walk.*\b[1-5]/6", line):  # a run has finished, others are under way
                break
        assert proc.poll() is None, "".join(seen)
        stdout, stderr, exit_s = ctrl_c(proc)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    stderr = "".join(seen) + stderr
    assert proc.returncode == 130, stderr
    assert exit_s < 2.0, f"exit took {exit_s:.2f} s"
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert "INTERRUPTED" in stdout and "(a) OL" in stdout
    partial = json.loads((out / "partial_results.json").read_text())
    assert partial["interrupted"]["stage"] == "robot 0"
    runs = partial["runs_finished"]
    assert 1 <= len(runs) < 6 and partial["cases"]["a"]["distances_m"] == [r["distance_m"] for r in runs]
    assert all(r["distance_m"] > 0 for r in runs)


@pytest.mark.parametrize("where", [{"workers": 1}, {"workers": 2}, {"cluster": "local:2"}],
                         ids=["serial", "pool", "dask-local"])
def test_a_cache_hit_returns_the_stored_result_without_running_the_job(tmp_path, where):
    ran = tmp_path / "ran.txt"
    jobs = [(n, str(ran)) for n in (3, -2, 5)]
    with JobRunner(**where, cache=ResultCache(tmp_path / "cache")) as runner:
        cold = runner.map(_logged_square, jobs, "cold")
    assert sorted(ran.read_text().split()) == ["-2", "3", "5"]
    cache = ResultCache(tmp_path / "cache")
    with JobRunner(**where, cache=cache) as runner:
        warm = runner.map(_logged_square, jobs, "warm")
        # One changed input: only that job runs.
        changed = runner.map(_logged_square, [*jobs[:2], (6, str(ran))], "changed")
    assert warm == cold == [{"n": n, "square": n * n} for n, _ in jobs]
    assert changed[2] == {"n": 6, "square": 36}
    assert sorted(ran.read_text().split()) == ["-2", "3", "5", "6"]
    assert cache.summary()["by_job"]["_logged_square"] == {"hits": 5, "misses": 1}


def test_a_corrupt_or_partial_entry_is_recomputed_and_no_cache_runs_everything(tmp_path):
    ran = tmp_path / "ran.txt"
    jobs = [(n, str(ran)) for n in range(4)]
    with JobRunner(cache=ResultCache(tmp_path / "cache")) as runner:
        cold = runner.map(_logged_square, jobs, "cold")
    entries = sorted((tmp_path / "cache").rglob("*.pkl"))
    assert len(entries) == 4
    entries[0].write_bytes(entries[0].read_bytes()[:-3])               # cut short
    data = bytearray(entries[1].read_bytes())
    data[-1] ^= 0xFF                                                   # one byte flipped
    entries[1].write_bytes(bytes(data))
    ran.write_text("")
    cache = ResultCache(tmp_path / "cache")
    with JobRunner(cache=cache) as runner:
        assert runner.map(_logged_square, jobs, "mended") == cold
    assert len(ran.read_text().split()) == 2 and cache.corrupt == 2
    with JobRunner(cache=None) as runner:
        assert runner.map(_logged_square, jobs, "bypass") == cold
    assert len(ran.read_text().split()) == 2 + 4


@pytest.mark.parametrize("where", [{"workers": 2}, {"cluster": "local:2"}], ids=["pool", "dask-local"])
def test_the_graph_runs_each_stage_after_what_it_needs_and_independent_stages_side_by_side(where):
    with JobRunner(**where) as runner:
        def waits(label: str):
            return lambda done: runner.map(_spans, [(label, 0.6)], label)[0]

        nodes = {"slow": Node(waits("slow"), priority=1), "beside": Node(waits("beside")),
                 "after": Node(lambda done: (done["slow"], runner.map(_spans, [("after", 0.05)], "after")[0]),
                               ("slow",))}
        done = run_graph(runner, nodes)
    slow, beside, (seen, after) = done["slow"], done["beside"], done["after"]
    assert seen == slow and after[1] >= slow[2]
    # The two independent stages shared the two workers: their waits overlapped.
    assert beside[1] < slow[2] and slow[1] < beside[2]
    assert graph_order(nodes) == ["slow", "beside", "after"]


def test_the_runner_counts_how_long_its_workers_were_busy():
    # Two workers: two stages side by side keep both busy; one job alone leaves one idle.
    with JobRunner(workers=2) as runner:
        t0 = time.monotonic()
        run_graph(runner, {s: Node(lambda done, s=s: runner.map(_spans, [(s, 0.4)] * 2, s)) for s in "ab"})
        both = runner.occupancy(time.monotonic() - t0)
    with JobRunner(workers=2) as runner:
        t1 = time.monotonic()
        runner.map(_spans, [("alone", 0.8)], "alone")
        alone = runner.occupancy(time.monotonic() - t1)
    assert both["jobs_run"] == 4 and both["busy_s"] >= 1.6 and both["workers"] == 2
    assert 0.75 <= both["busy_share"] <= 1.0
    assert alone["jobs_run"] == 1 and alone["busy_s"] >= 0.8 and alone["busy_share"] <= 0.55
    with JobRunner(workers=1) as serial:
        t2 = time.monotonic()
        serial.map(_spans, [("one", 0.3)] * 2, "one")
        one = serial.occupancy(time.monotonic() - t2)
    assert one["jobs_run"] == 2 and 0.9 <= one["busy_share"] <= 1.0
    assert JobRunner(cluster="local:1").occupancy(1.0)["busy_share"] is None


def test_a_graph_names_its_circles_and_unknown_stages_and_raises_a_stage_error():
    with pytest.raises(ValueError, match="circle"):
        graph_order({"a": Node(lambda d: 0, ("b",)), "b": Node(lambda d: 0, ("a",))})
    with pytest.raises(ValueError, match="unknown"):
        graph_order({"a": Node(lambda d: 0, ("z",))})
    joined = {**prefixed({"x": Node(lambda d: 1), "y": Node(lambda d: d["x"] + 1, ("x",))}, "r1: "),
              **prefixed({"x": Node(lambda d: 10), "y": Node(lambda d: d["x"] + 1, ("x",))}, "r2: ")}
    for workers in (1, 2):
        with JobRunner(workers=workers) as runner:
            assert run_graph(runner, joined)["r2: y"] == 11
            with pytest.raises(ZeroDivisionError):
                run_graph(runner, {"bad": Node(lambda d: 1 / 0), "fine": Node(lambda d: 1)})


def test_a_walk_that_ended_before_its_cap_serves_every_cap_it_ended_within(tmp_path):
    ran = tmp_path / "ran.txt"
    walks = [_Walk(2.0, 10.0, str(ran)), _Walk(50.0, 10.0, str(ran))]  # one falls, one reaches the cap
    cache = ResultCache(tmp_path / "cache")
    with JobRunner(cache=cache) as runner:
        cold = runner.map(_logged_walk, walks, "cap 10")
        longer = runner.map(_logged_walk, [dataclasses.replace(w, max_seconds=20.0) for w in walks], "cap 20")
        shorter = runner.map(_logged_walk, [dataclasses.replace(w, max_seconds=1.5) for w in walks], "cap 1.5")
    assert longer[0] == cold[0] == {"fell": True, "time_s": 2.0}
    assert longer[1] == {"fell": False, "time_s": 20.0} and shorter == [{"fell": False, "time_s": 1.5}] * 2
    # Ran: both at 10; at 20 only the one that reached its cap; at 1.5 both (the fall comes after it).
    assert ran.read_text().split("\n")[:-1] == ["2.0 10.0", "50.0 10.0", "50.0 20.0", "2.0 1.5", "50.0 1.5"]
    assert cache.summary()["by_job"]["_logged_walk"] == {"hits": 1, "misses": 5}


@pytest.mark.parametrize("where", [{"workers": 1}, {"workers": 2}], ids=["serial", "pool"])
def test_the_runner_adds_up_the_costs_its_jobs_report_and_nothing_for_a_cached_one(tmp_path, where):
    jobs = [(1, 0.5), (2, 0.25), (3, 1.0)]
    with JobRunner(**where, cache=ResultCache(tmp_path / "cache")) as runner:
        runner.map(_costed, jobs, "cold")
        runner.map(abs, [4, -5], "no costs")            # results without cost_s add nothing
        cold = runner.occupancy(10.0)
    assert cold["cost_s"] == pytest.approx({"physics": 1.75, "sensors": 0.175})
    assert cold["cost_share"]["physics"] == pytest.approx(1.75 / cold["busy_s"])
    with JobRunner(**where, cache=ResultCache(tmp_path / "cache")) as runner:
        runner.map(_costed, [*jobs, (4, 2.0)], "warm")   # three served, one run
        warm = runner.occupancy(10.0)
    assert warm["cost_s"] == pytest.approx({"physics": 2.0, "sensors": 0.2})
