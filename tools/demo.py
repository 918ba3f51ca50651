"""``mrmc demo``: the main job on the embedded default, headless.

The simulated Nao walks on the shipped open-loop cycle under the robot daemon (in this
process), while a scripted teacher runs as a separate ``mrmc teleop`` process and streams
corrections over Zenoh on loopback. The session is recorded to an ``.rrd``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from robot_side.config import EndpointConfig, ZenohConfig, load_config
from robot_side.transport import loopback_endpoint

log = logging.getLogger("mrmc.demo")

_TELEOP_GRACE_S = 5.0


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop_process(proc: subprocess.Popen, name: str) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=_TELEOP_GRACE_S)
        except subprocess.TimeoutExpired:
            log.warning("%s did not exit on SIGINT; killing it", name)
            proc.kill()
            proc.wait()
    return proc.returncode


def run_demo(*, seconds: float, out_dir: Path, endpoint_url: str = "sim", port: int | None = None) -> dict:
    """Run the demo and return its summary (the ``--json`` object plus details)."""
    from robot_side.daemon import run_daemon

    out_dir.mkdir(parents=True, exist_ok=True)
    rrd = out_dir / "demo.rrd"
    port = port or _free_port()
    config = load_config()
    config = dataclasses.replace(
        config,
        endpoint=EndpointConfig(url=endpoint_url),
        zenoh=ZenohConfig(config.zenoh.prefix, config.zenoh.robot, (loopback_endpoint(port),), ()),
    )
    teleop_cmd = [
        sys.executable, "-m", "tools.cli", "teleop", "--device", "scripted",
        "--connect", loopback_endpoint(port), "--seconds", str(seconds + 10.0),
        "--view", "none", "--json",
    ]
    teleop_out = out_dir / "teleop.json"
    log.info("starting the scripted teacher: %s", " ".join(teleop_cmd[2:]))
    with teleop_out.open("w") as fh:
        teacher = subprocess.Popen(teleop_cmd, stdout=fh, stderr=sys.stderr, env=dict(os.environ))
    try:
        log.info("running the daemon on %s for %.1f s, recording %s", endpoint_url, seconds, rrd)
        summary = run_daemon(config, seconds=seconds, record_path=rrd)
    finally:
        rc = _stop_process(teacher, "mrmc teleop")
    teacher_counters = {}
    try:
        teacher_counters = json.loads(teleop_out.read_text() or "{}")
    except json.JSONDecodeError:
        log.warning("the teacher's counters in %s are not JSON", teleop_out)
    s = summary.to_json()
    latency = summary.intake.get("latency_ms") if isinstance(summary.intake, dict) else None
    return {
        "rrd": str(rrd),
        "ticks": summary.ticks,
        "overruns": summary.overruns,
        "corrected_ticks": summary.corrected_ticks,
        "nonzero_corrected_ticks": summary.nonzero_corrected_ticks,
        "intervening_ticks": summary.intervening_ticks,
        "rejected": summary.rejected,
        "distance_m": summary.distance_m,
        "fallen": summary.fallen,
        "link_latency_ms": latency,
        "period_error_ms": s["period_error_ms"],
        "teacher": {"exit_code": rc, **teacher_counters},
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__.splitlines()[0]
    parser.add_argument("--seconds", type=float, default=20.0, help="session length (default 20)")
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder (default ./out)")
    parser.add_argument("--endpoint", default="sim", help="robot endpoint (default sim: the PyBullet Nao)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    if not args.seconds > 0:
        print("mrmc demo: --seconds must be > 0", file=sys.stderr)
        return 2
    t0 = time.monotonic()
    result = run_demo(seconds=args.seconds, out_dir=args.out, endpoint_url=args.endpoint)
    if args.json:
        print(json.dumps({k: result[k] for k in ("rrd", "ticks", "overruns", "corrected_ticks", "distance_m")}
                         | {"details": {k: v for k, v in result.items()
                                        if k not in ("rrd", "ticks", "overruns", "corrected_ticks", "distance_m")}}))
    else:
        lat = result["link_latency_ms"]
        lat_text = (f"p50 {lat['p50']:.2f} ms, p99 {lat['p99']:.2f} ms" if isinstance(lat, dict) and lat.get("p50") is not None
                    else "n/a")
        dist = result["distance_m"]
        print(f"ticks            {result['ticks']}  ({time.monotonic() - t0:.1f} s wall)")
        print(f"overruns         {result['overruns']}")
        print(f"link latency     {lat_text}")
        print(f"corrected ticks  {result['corrected_ticks']} ({result['nonzero_corrected_ticks']} non-zero)")
        print(f"distance walked  {'n/a' if dist is None else f'{dist:.2f} m'}{'  (fell)' if result['fallen'] else ''}")
        print(f"recording        {result['rrd']}")
        print(f"open it with     rerun {result['rrd']}")
    return 0
