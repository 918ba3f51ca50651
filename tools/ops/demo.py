"""``mrmc demo``: the main job on the embedded default, headless.

The simulated Nao walks on the shipped open-loop cycle under the robot daemon (in this
process), while a scripted teacher runs as a separate ``mrmc teleop`` process and streams
corrections over Zenoh on loopback. The session is recorded to an ``.rrd``.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import threading
import time
from pathlib import Path

from robot_side.link.stop_signals import stop_on_signals
from robot_side.recording.viewer import ViewerOptionError, ViewerOptions, add_viewer_arguments, viewer_options
from tools.ops.scripted_session import (
    add_zenoh_config_arguments,
    run_scripted_session,
    zenoh_configs_from,
)

log = logging.getLogger("mrmc.demo")

_JSON_KEYS = ("rrd", "ticks", "overruns", "corrected_ticks", "distance_m")


def run_demo(*, seconds: float, out_dir: Path, endpoint_url: str = "sim",
             stop_event: threading.Event | None = None, zenoh_configs: tuple[str, str] | None = None,
             viewer: ViewerOptions = ViewerOptions()) -> dict:
    """Run the demo (until ``seconds`` or ``stop_event``) and return its summary (the ``--json`` keys plus details)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    rrd = out_dir / "demo.rrd"
    log.info("running the daemon on %s for %.1f s, recording %s", endpoint_url, seconds, rrd)
    session = run_scripted_session(seconds=seconds, endpoint_url=endpoint_url, record_path=rrd, stop_event=stop_event,
                                   zenoh_configs=zenoh_configs, viewer=viewer)
    summary = session.summary
    s = summary.to_json()
    return {
        "rrd": str(rrd),
        "ticks": summary.ticks,
        "overruns": summary.overruns,
        "corrected_ticks": summary.corrected_ticks,
        "distance_m": summary.distance_m,
        "nonzero_corrected_ticks": summary.nonzero_corrected_ticks,
        "intervening_ticks": summary.intervening_ticks,
        "rejected": summary.rejected,
        "rejected_by_reason": dict(summary.rejected_by_reason),
        "rejected_text": summary.rejected_text,
        "fallen": summary.fallen,
        "link_latency_ms": s.get("sample_age_ms"),
        "period_error_ms": s["period_error_ms"],
        "teacher": {"exit_code": session.teacher_exit_code, **session.teacher},
        "failure": s.get("failure"),
        "exit_code": summary.exit_code,
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "The main job on the embedded default, headless: the simulated Nao, the daemon and a scripted teacher over Zenoh."
    parser.add_argument("--seconds", type=float, default=20.0, help="session length (default 20)")
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder (default ./out)")
    parser.add_argument("--endpoint", default="sim", help="robot endpoint (default sim: the PyBullet Nao)")
    add_zenoh_config_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    add_viewer_arguments(parser)


def main(args: argparse.Namespace) -> int:
    if not args.seconds > 0:
        print("mrmc demo: --seconds must be > 0", file=sys.stderr)
        return 2
    try:
        configs = zenoh_configs_from(args)
        viewer = viewer_options(args)
    except ValueError as exc:  # ViewerOptionError is one
        print(f"mrmc demo: {exc}", file=sys.stderr)
        return 2
    t0 = time.monotonic()
    # Ctrl-C ends the session after the current tick; the summary of what ran is still printed.
    with stop_on_signals("mrmc demo") as stop:
        try:
            result = run_demo(seconds=args.seconds, out_dir=args.out, endpoint_url=args.endpoint, stop_event=stop,
                              zenoh_configs=configs, viewer=viewer)
        except ViewerOptionError as exc:  # a --serve-web port taken: nothing ran
            print(f"mrmc demo: {exc}", file=sys.stderr)
            return 2
    result["interrupted"] = stop.is_set()
    # The daemon's own code when it stopped early (robot_side.safety.failure); else 130 (128 + SIGINT), as a
    # shell reports an interrupted command. The summary is printed either way.
    rc = result["exit_code"] or (130 if stop.is_set() else 0)
    if args.json:
        details = {k: v for k, v in result.items() if k not in _JSON_KEYS}
        print(json.dumps({k: result[k] for k in _JSON_KEYS} | {"details": details}))
        return rc
    lat = result["link_latency_ms"]
    lat_text = (f"p50 {lat['p50']:.2f} ms, p99 {lat['p99']:.2f} ms (sample age at the tick)"
                if isinstance(lat, dict) and lat.get("p50") is not None else "n/a")
    dist = result["distance_m"]
    print(f"ticks            {result['ticks']}  ({time.monotonic() - t0:.1f} s wall)")
    print(f"overruns         {result['overruns']}")
    print(f"link latency     {lat_text}")
    print(f"corrected ticks  {result['corrected_ticks']} ({result['nonzero_corrected_ticks']} non-zero)")
    print(f"rejected samples {result['rejected_text']}")
    print(f"distance walked  {'n/a' if dist is None else f'{dist:.2f} m'}{'  (fell)' if result['fallen'] else ''}")
    print(f"recording        {result['rrd']}")
    print(f"open it with     rerun {result['rrd']}")
    if result["failure"] is not None:
        f = result["failure"]
        print(f"stopped early    at tick {f.get('tick')}: {f.get('kind')}: {f.get('detail')} (exit code {rc})")
    elif stop.is_set():
        print(f"interrupted      by Ctrl-C, {time.monotonic() - t0:.1f} s into a {args.seconds:g} s session")
    return rc
