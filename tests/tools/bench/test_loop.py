"""The loop benchmark at a tiny size: the daemon's real tick under a real teleop, both logging arms."""

import json
import subprocess
import sys


def test_bench_loop_compare_send_json_at_tiny_size():
    out = subprocess.run(
        [sys.executable, "-m", "tools.cli", "bench", "loop", "--seconds", "1.5", "--endpoint", "standin",
         "--compare-send", "--repeats", "1", "--json"],
        capture_output=True, text=True, timeout=180, check=True,
    )
    r = json.loads(out.stdout)
    assert r["kind"] == "send" and r["repeats"] == 1
    for arm in ("send_thread", "send_in_tick"):
        a = r[arm]
        assert 0.0 < a["logging_ms_p50_median"] <= a["logging_ms_p99_median"] < 1000.0, arm
        assert a["tick_work_ms_p99_median"] > 0.0 and len(a["overruns"]) == 1
        # Both arms time the sends, wherever they ran.
        assert a["sender_send_ms_p99_median"] > 0.0
    assert r["logging_share_of_budget_p99"] == r["send_thread"]["logging_ms_p99_median"] / 20.0
