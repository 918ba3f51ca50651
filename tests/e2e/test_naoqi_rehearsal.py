"""Three rehearsals in a row against one `mrmc sim naoqi`, as a new user would run them: each
`mrmc robot` starts from the crouch the previous one's rest() left, walks, and rests again."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

requires_qi = pytest.mark.skipif(importlib.util.find_spec("qi") is None, reason="qi (mrmc[naoqi]) is not installed")
REPO = Path(__file__).resolve().parents[2]
WALK_S = 6.0


@requires_qi
def test_three_rehearsals_in_a_row_each_walk_from_the_previous_rest():
    from sim_bridge.servers.naoqi import connect_session, start_server_process, stop_server_process
    from tests.conftest import free_tcp_port

    port = free_tcp_port()
    server = start_server_process(port)
    session = connect_session(f"tcp://127.0.0.1:{port}", services=("MrmcSimTruth",))
    truth = session.service("MrmcSimTruth")
    runs = []
    try:
        for _ in range(3):
            zport = free_tcp_port()
            proc = subprocess.run(
                [sys.executable, "-m", "tools.cli", "robot", "--endpoint", f"naoqi://127.0.0.1:{port}",
                 "--listen", f"tcp/127.0.0.1:{zport}", "--seconds", str(WALK_S), "--json"],
                cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)), capture_output=True, text=True, timeout=120)
            assert proc.returncode == 0, proc.stderr[-3000:]
            summary = json.loads(proc.stdout)
            runs.append((summary, truth.groundTruth(), truth.callCounts().get("ALMotion.rest", 0)))
    finally:
        session.close()
        stop_server_process(server)
    for i, (summary, after, rests) in enumerate(runs):
        print(f"rehearsal {i + 1}: start posture {summary['start_posture']}, fallen {summary['fallen']}, "
              f"ticks {summary['ticks']}, robot fallen after rest {after['fallen']}")
        # It walked the whole time asked (no fall, not even after the first 5 s), then rested.
        assert not summary["fallen"] and summary["failure"] is None and not after["fallen"]
        assert summary["ticks"] == round(WALK_S * 50) + sum(a["ticks"] for a in summary["start_posture"])
        assert rests == i + 1
        if i > 0:
            # From the previous run's rest (a crouch): brought to the walk's start first, slowly.
            (approach,) = summary["start_posture"]
            assert approach["tick"] == approach["ticks"] - 1 and approach["max_leg_delta_rad"] > 0.5
            assert approach["seconds"] >= approach["max_leg_delta_rad"] / 0.5 - 0.02
