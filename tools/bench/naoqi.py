"""``mrmc bench naoqi``: per-tick I/O cost of ``NaoqiEndpoint`` against the simulated Nao's NAOqi server.

It starts ``mrmc sim naoqi`` in a subprocess on a free loopback port, enters a
``NaoqiEndpoint`` (real libqi both sides), and runs the daemon's tick shape at 50 Hz: one
batched ``ALMemory.getListData`` read (42 keys) and one non-blocking joint command
(``setAngles``, or a DCM ``setAlias`` with ``--mode dcm``), holding the standing posture with
a small arm swing. ``tick_io_ms`` is, per tick, the read's round trip plus the command's
round trip (call to reply, taken from libqi's future callback); a tick of the real daemon
only waits for the read, so this is an upper bound on what the endpoint adds to a tick.

    mrmc bench naoqi [--seconds 10] [--mode almotion|dcm] [--json]
    -> {"tick_io_ms": {"p50", "p99", "max"}, "ticks", "read_ms": {...}, "write_ms": {...}, ...}
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import socket
import sys
import time

import numpy as np

from robot_side.common.stats import percentiles

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=10.0, help="ticks to run, in seconds at 50 Hz (default 10)")
    parser.add_argument("--mode", choices=("almotion", "dcm"), default="almotion", help="how joint targets are sent")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_bench(*, seconds: float = 10.0, mode: str = "almotion") -> dict:
    """Run the benchmark; returns the ``--json`` object."""
    from robot_side.nao_model.body import JOINT_INDEX
    from robot_side.endpoints.naoqi.endpoint import NaoqiEndpoint
    from robot_side.common.pacing import RatePacer
    from sim_bridge.servers.naoqi import start_server_process, stop_server_process

    port = _free_port()
    proc = start_server_process(port)
    try:
        # A stall on a shared machine is counted (missed_reads), not fatal, in a benchmark.
        ep = NaoqiEndpoint(url=f"naoqi://127.0.0.1:{port}", mode=mode, stiffness_ramp_s=0.1, missed_ticks_allowed=50)
        ticks = max(1, int(round(seconds / ep.period_s)))
        read_ms = np.full(ticks, np.nan)
        with ep:
            stand = np.asarray(ep.read_sensors().joint_positions_rad, dtype=float)
            writes_before = ep.io_stats.writes
            arm = JOINT_INDEX["LShoulderPitch"]
            pacer = RatePacer(1.0 / ep.period_s)
            pacer.wait_next()
            t0 = time.perf_counter()
            for k in range(ticks):
                missed = ep.io_stats.missed_reads
                ep.read_sensors()
                # A missed read (no answer within the period) counts as one whole period.
                read_ms[k] = ep.io_stats.last_read_ms if ep.io_stats.missed_reads == missed else ep.period_s * 1e3
                q = stand.copy()
                q[arm] += 0.2 * np.sin(2 * np.pi * k / 50.0)
                ep.command_joints(q)
                pacer.wait_next()
            wall_s = time.perf_counter() - t0
            time.sleep(0.1)  # the last command's reply
            stats = ep.io_stats.report()
            sent = ep.io_stats.writes - writes_before
            write_ms = np.asarray(list(ep.io_stats.write_ms), dtype=float)[-sent:] if sent > 0 else np.zeros(0)
    finally:
        stop_server_process(proc)
    n = min(ticks, write_ms.size)
    tick_io = read_ms[:n] + write_ms[:n]
    return {
        "tick_io_ms": percentiles(tick_io),
        "ticks": ticks,
        "read_ms": percentiles(read_ms),
        "write_ms": percentiles(write_ms),
        "missed_reads": stats["missed_reads"],
        "late_writes": stats["late_writes"],
        "failed_writes": stats["failed_writes"],
        "mode": mode,
        "keys_per_read": 42,
        "late_ticks": pacer.late,
        "wall_s": wall_s,
        "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine()},
    }


def main(args: argparse.Namespace) -> int:
    if not args.seconds > 0:
        print("mrmc bench naoqi: --seconds must be > 0", file=sys.stderr)
        return 2
    result = run_bench(seconds=args.seconds, mode=args.mode)
    if args.json:
        print(json.dumps(result))
        return 0
    io, rd, wr = result["tick_io_ms"], result["read_ms"], result["write_ms"]
    print(f"ticks         {result['ticks']} ({result['mode']}, {result['wall_s']:.1f} s)")
    print(f"tick I/O      p50 {io['p50']:.2f} ms, p99 {io['p99']:.2f} ms, max {io['max']:.2f} ms (read + command round trips)")
    print(f"read          p50 {rd['p50']:.2f} ms, p99 {rd['p99']:.2f} ms (ALMemory.getListData, 42 keys)")
    print(f"command       p50 {wr['p50']:.2f} ms, p99 {wr['p99']:.2f} ms")
    print(f"missed reads  {result['missed_reads']}, late commands {result['late_writes']}")
    return 0
