"""tools.jobs: one job runner for every experiment -- same results in job order wherever they run; one Ctrl-C
stops it all within 2 s with the finished runs printed and saved."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from tools.jobs import Interrupted, JobRunner, parse_cluster

JOBS = [7, -3, 0, 12, -5, 4, -1, 9]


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
            # The evaluation's progress is per robot ("robot 0": the default robot seed).
            if re.search(r"robot 0.*\b[1-5]/6", line):  # a run has finished, others are under way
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
