"""``mrmc bench soak``: the daemon for N minutes under a 1 kHz teacher stream, recording.

    mrmc bench soak [--minutes 10] [--endpoint sim] [--sample-s 5] [--out DIR] [--config FILE] [--json]

Two real processes on loopback: ``mrmc robot --record`` and a scripted ``mrmc teleop`` at
1 kHz. Every ``--sample-s`` the daemon's resident memory (``/proc/PID/status`` VmRSS) and
the .rrd's size are sampled. Reported: the resident-memory slope (MB/h, the Theil-Sen slope
of the samples after the first fifth of the run, the warm-up; also over the last third, which
tells a leak, whose slope stays, from an allocator's warm-up, whose slope falls), the .rrd's growth
(MB/min), and from the daemon's own summary its overruns and period error (an overrun
"beyond 2 periods" is a tick starting more than 40 ms late). With ``--out`` a plot of both
series is written (``soak.png``). The machine's load average at start and end is reported,
because the CPU may be shared.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from tools.bench.fault_rig import StateWatcher, start_daemon, start_teleop
from tools.progress import progress as progress_bar
from tools.report import print_report
from tools.ops.scripted_session import free_tcp_port

log = logging.getLogger("mrmc.bench.soak")

PERIOD_MS = 20.0
WARMUP_FRACTION = 0.2


def resident_mb(pid: int) -> float:
    """VmRSS of a process, MB (1e6 bytes)."""
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024 / 1e6
    raise RuntimeError(f"no VmRSS for pid {pid}")


def slope_per_hour(t_s: np.ndarray, y: np.ndarray) -> float | None:
    """Theil-Sen slope (the median of pairwise slopes) of ``y`` against ``t_s``, per hour.

    Robust to the short spikes a shared machine puts into resident memory (a writer thread
    that falls behind for a moment); None with fewer than 3 points.
    """
    if len(t_s) < 3 or np.ptp(t_s) <= 0:
        return None
    from scipy.stats import theilslopes

    return float(theilslopes(y, t_s)[0] * 3600.0)


def _plot(out: Path, t_s: np.ndarray, rss_mb: np.ndarray, rrd_mb: np.ndarray, warm_s: float) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    a.plot(t_s / 60, rss_mb, ".-")
    a.axvline(warm_s / 60, color="grey", ls=":", label="end of warm-up")
    a.set_ylabel("daemon resident MB")
    a.legend()
    b.plot(t_s / 60, rrd_mb, ".-", color="C1")
    b.set_ylabel(".rrd MB")
    b.set_xlabel("minutes")
    fig.suptitle("mrmc bench soak")
    out.mkdir(parents=True, exist_ok=True)
    path = out / "soak.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def run(*, minutes: float = 10.0, endpoint: str = "sim", sample_s: float = 5.0, out: Path | None = None,
        config: Path | None = None) -> dict[str, Any]:
    seconds = minutes * 60.0
    load_start = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "soak.rrd"
        port = free_tcp_port()
        daemon = start_daemon(port, endpoint=endpoint, record=rrd, config=config)
        teleop = None
        progress = None
        samples: list[tuple[float, float, float]] = []
        try:
            with StateWatcher(port) as watcher:
                if not watcher.wait(lambda st: len(st) >= 25 or daemon.proc.poll() is not None, timeout_s=60.0) \
                        or daemon.proc.poll() is not None:
                    raise RuntimeError("the daemon never ticked")
            teleop = start_teleop(port)
            n_samples = max(1, int(seconds // sample_s))
            progress = progress_bar(n_samples, "soak")
            t0 = time.monotonic()
            for i in range(1, n_samples + 1):
                time.sleep(max(0.0, t0 + i * sample_s - time.monotonic()))
                if daemon.proc.poll() is not None:
                    break  # it ended itself (a failure): its summary says why
                samples.append((time.monotonic() - t0, resident_mb(daemon.pid), rrd.stat().st_size / 1e6))
                progress.update()
        finally:
            if progress is not None:
                progress.close()
            teacher_rc = teleop.stop()[0] if teleop is not None else None
            rc, stdout, err = daemon.stop(signal.SIGINT, timeout_s=60.0)
        summary = daemon.json_summary(stdout) or {}
        final_rrd_mb = rrd.stat().st_size / 1e6 if rrd.exists() else None
    load_end = os.getloadavg()
    a = np.asarray(samples, dtype=float).reshape(-1, 3)
    t_s, rss, rrd_mb = a[:, 0], a[:, 1], a[:, 2]
    warm_s = WARMUP_FRACTION * seconds
    after = t_s >= warm_s
    period_error = summary.get("period_error_ms") or {}
    result: dict[str, Any] = {
        "minutes": minutes, "endpoint": endpoint, "samples": len(samples),
        "rss_mb": {"first": float(rss[0]) if len(rss) else None, "last": float(rss[-1]) if len(rss) else None,
                   "max": float(rss.max()) if len(rss) else None},
        "rss_slope_mb_per_h": slope_per_hour(t_s[after], rss[after]),
        "rss_slope_mb_per_h_whole_run": slope_per_hour(t_s, rss),
        # Whether the growth levels off: a leak keeps its slope, an allocator's warm-up loses it.
        "rss_slope_mb_per_h_last_third": slope_per_hour(t_s[t_s >= seconds * 2 / 3], rss[t_s >= seconds * 2 / 3]),
        "rrd_mb_per_min": None if (s := slope_per_hour(t_s, rrd_mb)) is None else s / 60.0,
        "rrd_final_mb": final_rrd_mb,
        "ticks": summary.get("ticks"), "overruns": summary.get("overruns"),
        "period_error_ms": period_error,
        "overruns_beyond_2_periods": None if period_error.get("max") is None
        else bool(period_error["max"] > 2 * PERIOD_MS),
        "samples_accepted": (summary.get("intake") or {}).get("accepted"),
        "daemon_exit_code": rc, "teacher_exit_code": teacher_rc, "failure": summary.get("failure"),
        "load_average_start": list(load_start), "load_average_end": list(load_end),
        "series": {"t_s": t_s.tolist(), "rss_mb": rss.tolist(), "rrd_mb": rrd_mb.tolist()},
    }
    if out is not None and len(samples):
        result["plot"] = str(_plot(out, t_s, rss, rrd_mb, warm_s))
    return result


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--minutes", type=float, default=10.0, help="how long to run (default 10)")
    parser.add_argument("--endpoint", default="sim", help="the daemon's endpoint (default sim)")
    parser.add_argument("--sample-s", type=float, default=5.0, help="seconds between memory samples")
    parser.add_argument("--out", type=Path, default=None, help="write soak.png here")
    parser.add_argument("--config", type=Path, default=None, help="a daemon TOML config for the soaked daemon")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    if not args.minutes > 0 or not args.sample_s > 0 or args.minutes * 60 < 3 * args.sample_s:
        print("mrmc bench soak: --minutes must cover at least 3 samples of --sample-s", file=sys.stderr)
        return 2
    r = run(minutes=args.minutes, endpoint=args.endpoint, sample_s=args.sample_s, out=args.out, config=args.config)
    fmt = lambda v, f: "n/a" if v is None else format(v, f)  # noqa: E731
    pe = r["period_error_ms"]
    table = (f"soak {r['minutes']:g} min on {r['endpoint']}: {r['ticks']} ticks, overruns {r['overruns']}, "
             f"period error max {fmt(pe.get('max'), '.1f')} ms (beyond 2 periods: {r['overruns_beyond_2_periods']})\n"
             f"resident memory {fmt(r['rss_mb']['first'], '.1f')} -> {fmt(r['rss_mb']['last'], '.1f')} MB, "
             f"slope {fmt(r['rss_slope_mb_per_h'], '.2f')} MB/h after the warm-up "
             f"({fmt(r['rss_slope_mb_per_h_whole_run'], '.2f')} MB/h over the whole run, "
             f"{fmt(r['rss_slope_mb_per_h_last_third'], '.2f')} MB/h over its last third)\n"
             f".rrd {fmt(r['rrd_mb_per_min'], '.2f')} MB/min, {fmt(r['rrd_final_mb'], '.1f')} MB at the end\n"
             f"load average {r['load_average_start'][0]:.2f} at start, {r['load_average_end'][0]:.2f} at end"
             + (f"\nthe daemon stopped itself: {r['failure']}" if r["failure"] else "")
             + (f"\nplot: {r['plot']}" if "plot" in r else ""))
    print_report(table, r, as_json=args.json)
    return 0
