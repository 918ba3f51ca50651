"""``mrmc bench lola``: the LoLA bridge's per-frame answers, measured from the simulated LoLA's side.

It serves the simulated Nao on a LoLA socket (``sim_bridge.servers.lola``, 83.33 Hz) in this
process, runs the real daemon (``mrmc robot --endpoint lola://...``, its bridge process and
the walk) for ``--seconds``, and reads what LoLA saw: every frame's answer latency (the
sensor map sent -> the actuator map received), late answers (after the 12 ms frame) and
missed ones, plus the daemon's 50 Hz overruns. It also times the shared memory between the
daemon and the bridge (``robot_side.endpoints.lola.shared_memory``: one targets write, one sensors read, in
microseconds), the reason a pipe was not needed. ``--plot`` draws the latency over time and
its distribution.

    mrmc bench lola [--seconds 20] [--realtime] [--json] [--plot OUT.png]
    -> {"answer_ms": {"p50", "p99", "max"}, "frames", "late_answers", "missed_answers",
        "daemon": {"ticks", "overruns", "exit_code"}, "link_us": {...}, ...}
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from robot_side.common.stats import percentiles

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=20.0, help="how long the daemon drives (default 20)")
    parser.add_argument("--plot", metavar="OUT.png", help="answer latency over time and its histogram")
    parser.add_argument("--realtime", action="store_true",
                        help="the simulated LoLA's loop and the daemon at real-time priority (SCHED_FIFO), as on a "
                             "robot; if permitted")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def link_costs_us(n: int = 20000) -> dict[str, dict]:
    """Microseconds per write/read of the daemon <-> bridge shared memory."""
    from robot_side.endpoints.lola.shared_memory import LolaLink
    from robot_side.endpoints.lola.messages import SENSOR_LENGTHS

    link = LolaLink.create()
    try:
        q, k = np.zeros(26), np.ones(26)
        values = {key: np.zeros(m) for key, m in SENSOR_LENGTHS.items()}
        out = {}
        for name, call in (("write_targets", lambda: link.write_targets(q, k)), ("read_targets", link.read_targets),
                           ("write_sensors", lambda: link.write_sensors(1, 1, values)),
                           ("read_sensors", link.read_sensors)):
            times = np.empty(n)
            for i in range(n):
                t0 = time.perf_counter_ns()
                call()
                times[i] = (time.perf_counter_ns() - t0) / 1e3
            out[name] = percentiles(times)
        return out
    finally:
        link.remove()


def _realtime_child() -> None:
    # In the daemon's process before it starts (subprocess preexec_fn): below LoLA's and the bridge's priority.
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(5))
    except (AttributeError, PermissionError, OSError):
        pass


def run_bench(*, seconds: float, plot: str | None = None, realtime: bool = False) -> dict:
    from sim_bridge.servers.lola import LolaSimServer
    from tools.progress import progress
    from tools.ops.scripted_session import free_tcp_port

    folder = Path(tempfile.mkdtemp(prefix="mrmc-lola-"))
    socket_path = folder / "robocup"
    try:
        with LolaSimServer(socket_path=str(socket_path), realtime=realtime) as server:
            cmd = [sys.executable, "-m", "tools.cli", "robot", "--endpoint", f"lola://{socket_path}",
                   "--listen", f"tcp/127.0.0.1:{free_tcp_port()}", "--seconds", str(seconds), "--json"]
            daemon = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                      env=dict(os.environ), preexec_fn=_realtime_child if realtime else None)
            with progress(int(seconds) + 1, "bench lola") as bar:
                start = time.monotonic()
                while daemon.poll() is None and time.monotonic() - start < seconds + 60:
                    time.sleep(1.0)
                    if server.connected.is_set() and bar.n < bar.total:
                        bar.update(1)
            out, err = daemon.communicate(timeout=60)
            summary = server.summary()
        # The server's thread has stopped: its records are complete.
        n = len(server.records["answer_ms"])
        answers = np.asarray(server.records["answer_ms"][:n], dtype=float)
        t_ns = np.asarray(server.records["t_send_ns"][:n])
        t_s = (t_ns - t_ns[0]) / 1e9
        client = np.asarray(server.records["client"][:n])
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    try:
        daemon_summary = json.loads(out)
    except json.JSONDecodeError:
        raise RuntimeError(f"the daemon printed no summary (exit {daemon.returncode}): {err.strip()[-500:]}") from None
    served = client > 0
    result = {
        "seconds": seconds, "realtime": realtime, "frames": summary["frames"], "answers": summary["answers"],
        "answer_ms": summary["answer_ms"], "late_answers": summary["late_answers"],
        "missed_answers": summary["missed_answers"], "wrong_maps": summary["wrong_maps"],
        "sim_late_frames": summary.get("late_frames"), "sim_overruns": summary.get("overruns"),
        "daemon": {"ticks": daemon_summary["ticks"], "overruns": daemon_summary["overruns"],
                   "late": daemon_summary["late"], "exit_code": daemon.returncode,
                   "tick_work_ms": daemon_summary["tick_work_ms"]},
        "link_us": link_costs_us(),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
    }
    if plot:
        _plot(t_s[served], answers[served], plot)
        result["plot"] = plot
    return result


def _plot(t_s: np.ndarray, answer_ms: np.ndarray, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = np.isfinite(answer_ms)
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 3.8))
    a.plot(t_s[ok], answer_ms[ok], ".", ms=2)
    a.axhline(12.0, color="r", lw=1, label="12 ms frame")
    a.set_xlabel("time (s)")
    a.set_ylabel("answer latency (ms)")
    a.set_title("LoLA frame -> bridge answer")
    a.legend(loc="upper right")
    b.hist(answer_ms[ok], bins=60)
    b.set_xlabel("answer latency (ms)")
    b.set_ylabel("frames")
    b.set_yscale("log")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(args: argparse.Namespace) -> int:
    if not 1.0 <= args.seconds <= 3600.0:
        print(f"mrmc bench lola: --seconds {args.seconds}: allowed range is 1 .. 3600", file=sys.stderr)
        return 2
    try:
        result = run_bench(seconds=args.seconds, plot=args.plot, realtime=args.realtime)
    except (RuntimeError, OSError) as exc:
        print(f"mrmc bench lola: {exc}", file=sys.stderr)
        return 1
    a = result["answer_ms"]
    log.info("%d frames: answer p50 %.3f ms, p99 %.3f ms, max %.3f ms; %d late, %d missed; daemon overruns %d",
             result["frames"], a["p50"] or float("nan"), a["p99"] or float("nan"), a["max"] or float("nan"),
             result["late_answers"], result["missed_answers"], result["daemon"]["overruns"])
    if args.json:
        print(json.dumps(result))
    return 0
