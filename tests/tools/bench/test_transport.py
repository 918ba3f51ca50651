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
    from tools.bench.transport import _blocks

    blocks = _blocks(1234, 500)
    assert blocks == [(0, 500), (500, 500), (1000, 234)]
    assert [s for first, n in _blocks(7, 3) for s in range(first, first + n)] == list(range(7))


def test_bench_transport_over_mutual_tls_beside_plain_tcp(tmp_path):
    """--zenoh-config: the stream over the keys-init link (mutual TLS + access control) in the same run."""
    from tools.ops.keys import init_keys

    issued = init_keys(tmp_path / "keys", robot="nao", teachers=["alice"])
    out = subprocess.run(
        [sys.executable, "-m", "tools.cli", "bench", "transport", "--rate-hz", "200", "--seconds", "0.5",
         "--zenoh-config", str(issued.robot_config), "--sender-zenoh-config", str(issued.peer_configs["alice"]),
         "--json"],
        capture_output=True, text=True, timeout=90, check=True,
    )
    result = json.loads(out.stdout)
    c = result["configured"]
    assert c["endpoint"].startswith("tls/127.0.0.1:") and c["received"] == 100 and c["loss"] == 0.0
    assert result["received"] == 100
    assert 0.0 < c["latency_ms"]["p50"] <= c["latency_ms"]["p99"] < 1000.0
    assert c["p99_ratio_vs_plain_tcp"] > 0


def test_bench_transport_refuses_a_sender_the_policy_does_not_admit(tmp_path):
    """An observer's certificate: the access policy drops every sample of the configured stream."""
    from tools.ops.keys import init_keys

    issued = init_keys(tmp_path / "keys", robot="nao", teachers=["alice"], observers=["eve"])
    out = subprocess.run(
        [sys.executable, "-m", "tools.cli", "bench", "transport", "--rate-hz", "200", "--seconds", "0.5",
         "--zenoh-config", str(issued.robot_config), "--sender-zenoh-config", str(issued.peer_configs["eve"]),
         "--json"],
        capture_output=True, text=True, timeout=90, check=True,
    )
    result = json.loads(out.stdout)
    assert result["configured"]["received"] == 0 and result["received"] == 100
