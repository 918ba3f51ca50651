"""The transport benchmark at a tiny size: two real processes, Zenoh and UDP on loopback."""

import json
import subprocess
import sys


def test_bench_transport_json_at_tiny_size():
    out = subprocess.run(
        [sys.executable, "-m", "tools.cli", "bench", "transport", "--rate-hz", "200", "--seconds", "0.5", "--json"],
        capture_output=True, text=True, timeout=60, check=True,
    )
    result = json.loads(out.stdout)
    assert result["sent"] == 100
    assert result["received"] == 100 and result["loss"] == 0.0
    assert result["udp_received"] == 100
    for key in ("latency_ms", "udp_latency_ms"):
        stats = result[key]
        assert 0.0 < stats["p50"] <= stats["p99"] <= stats["max"] < 1000.0


def test_interleaving_blocks_cover_every_sequence_once():
    from tools.bench_transport import _blocks

    blocks = _blocks(1234, 500)
    assert blocks == [(0, 500), (500, 500), (1000, 234)]
    assert [s for first, n in _blocks(7, 3) for s in range(first, first + n)] == list(range(7))
