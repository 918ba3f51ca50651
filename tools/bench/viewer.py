"""``mrmc bench viewer``: does a live Rerun viewer get every tick frame, and what does it cost?

A real headless receiver (``rerun --port P --save FILE``, the viewer binary rerun-sdk ships)
stands in for a teacher's viewer. Each repeat runs the same ``mrmc robot --endpoint sim
--seconds T --record ...`` three times as separate processes:

- ``file``: the recording only (the baseline);
- ``live``: plus ``--rerun-url`` to the receiver; the receiver's file is read back and its
  tick frames counted against the ticks the daemon ran;
- ``spawn``: plus ``--spawn`` with no display (DISPLAY/WAYLAND_DISPLAY removed): the warning
  lines it prints are counted.

It reports each run's wall time (process start to exit), the medians, the differences to
the baseline, and the share of tick frames the receiver got. The runs allow any number of
overruns in a row (``[safety] max_overruns_in_row = 1000``): this measures delivery to the
viewer, and a loaded machine must not end a run early (the daemon's default stops at 5).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.link.exposure import LOOPBACK_HOST
from tools.progress import progress
from tools.ops.scripted_session import free_tcp_port

log = logging.getLogger("mrmc.bench.viewer")

_RECEIVER_START_S = 20.0


def start_receiver(port: int, save_path: Path) -> subprocess.Popen:
    """``rerun --port PORT --save FILE`` (no window) on loopback, once it accepts connections."""
    proc = subprocess.Popen([sys.executable, "-m", "rerun", "--port", str(port), "--bind", LOOPBACK_HOST,
                             "--save", str(save_path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + _RECEIVER_START_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the Rerun receiver exited (rc {proc.returncode}): "
                               f"{proc.stderr.read().decode(errors='replace')[-300:]}")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return proc
        time.sleep(0.1)
    proc.kill()
    raise RuntimeError(f"the Rerun receiver did not listen on port {port} within {_RECEIVER_START_S:.0f} s")


def stop_receiver(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _run_robot(seconds: float, record: Path, extra: list[str], env: dict[str, str]) -> dict[str, Any]:
    config = record.with_suffix(".toml")
    config.write_text("[safety]\nmax_overruns_in_row = 1000\n")
    cmd = [sys.executable, "-m", "tools.cli", "robot", "--endpoint", "sim", "--config", str(config),
           "--seconds", str(seconds),
           "--record", str(record), "--listen", f"tcp/127.0.0.1:{free_tcp_port()}", "--json", *extra]
    t0 = time.monotonic()
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=seconds + 120)
    wall_s = time.monotonic() - t0
    if done.returncode != 0:
        raise RuntimeError(f"mrmc robot {' '.join(extra)} exited {done.returncode}: {done.stderr[-400:]}")
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    return {"wall_s": wall_s, "ticks": int(summary["ticks"]), "stderr": done.stderr}


def received_ticks(path: Path) -> int:
    """Tick frames (rows of robot/timing) in a recording."""
    from tools.logs.walk_log import read_walk_log

    return int(len(read_walk_log(path).tick))


def run(*, seconds: float = 5.0, repeats: int = 3) -> dict[str, Any]:
    env = dict(os.environ)
    no_display = {k: v for k, v in env.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    runs: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="mrmc-bench-viewer-") as tmp:
        tmpdir = Path(tmp)
        bar = progress(3 * repeats, "bench viewer")
        for r in range(repeats):
            base = _run_robot(seconds, tmpdir / f"file{r}.rrd", [], env)
            bar.update()
            port = free_tcp_port()
            saved = tmpdir / f"received{r}.rrd"
            receiver = start_receiver(port, saved)
            try:
                live = _run_robot(seconds, tmpdir / f"live{r}.rrd", ["--rerun-url", f"rerun+http://127.0.0.1:{port}/proxy"],
                                  env)
            finally:
                stop_receiver(receiver)
            bar.update()
            got = received_ticks(saved)
            spawn = _run_robot(seconds, tmpdir / f"spawn{r}.rrd", ["--spawn"], no_display)
            bar.update()
            spawn_lines = [ln for ln in spawn["stderr"].splitlines() if "--spawn" in ln]
            runs.append({
                "file_wall_s": base["wall_s"], "live_wall_s": live["wall_s"], "spawn_wall_s": spawn["wall_s"],
                "ticks": live["ticks"], "received_ticks": got, "received_share": got / max(1, live["ticks"]),
                "spawn_warning_lines": len(spawn_lines), "spawn_warning": spawn_lines[0] if spawn_lines else None,
            })
        bar.close()

    def med(key: str) -> float:
        return float(np.median([r[key] for r in runs]))

    return {
        "seconds": seconds, "repeats": repeats, "runs": runs,
        "file_wall_s_median": med("file_wall_s"), "live_wall_s_median": med("live_wall_s"),
        "spawn_wall_s_median": med("spawn_wall_s"),
        "live_minus_file_s_median": float(np.median([r["live_wall_s"] - r["file_wall_s"] for r in runs])),
        "spawn_minus_file_s_median": float(np.median([r["spawn_wall_s"] - r["file_wall_s"] for r in runs])),
        "received_share_min": min(r["received_share"] for r in runs),
        "spawn_warning_lines_max": max(r["spawn_warning_lines"] for r in runs),
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=5.0, help="session length of each run (default 5)")
    parser.add_argument("--repeats", type=int, default=3, help="repeats of the three runs (default 3)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    if not args.seconds > 0 or args.repeats < 1:
        print("mrmc bench viewer: --seconds must be > 0 and --repeats >= 1", file=sys.stderr)
        return 2
    result = run(seconds=args.seconds, repeats=args.repeats)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{result['repeats']} x 3 runs of {result['seconds']:.1f} s (mrmc robot --endpoint sim)")
    print(f"wall s, median    file only {result['file_wall_s_median']:.2f}   + --rerun-url "
          f"{result['live_wall_s_median']:.2f} ({result['live_minus_file_s_median']:+.2f})   + --spawn, no display "
          f"{result['spawn_wall_s_median']:.2f} ({result['spawn_minus_file_s_median']:+.2f})")
    print(f"receiver got      {min(r['received_ticks'] for r in result['runs'])} of "
          f"{max(r['ticks'] for r in result['runs'])} tick frames at worst ({result['received_share_min']:.1%})")
    print(f"--spawn warning   {result['spawn_warning_lines_max']} line(s): {result['runs'][0]['spawn_warning']}")
    return 0
