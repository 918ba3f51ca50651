"""``mrmc bench faults``: the robot's behaviour under faults, measured from outside with real processes.

    mrmc bench faults [--scenario teacher-loss|link-stall|fuzz|recording-kill|all] [--runs 5]
                      [--messages 100000] [--stall-s 2] [--endpoint sim|standin] [--out DIR] [--json]

* ``teacher-loss``: a scripted ``mrmc teleop`` process holds the deadman and corrects; it is
  SIGKILLed or SIGSTOPped (alternately, ``--runs`` times). Measured on the robot's state
  broadcast (a watcher session): ms from the signal to the first state with zero applied
  correction and not intervening, and, after SIGCONT, s until the teacher intervenes again
  (the same two processes, no restart).
* ``link-stall``: a sender speaking the README's wire format streams at 1 kHz through a TCP
  relay (``tools.bench.tcp_relay``) that stalls ``--stall-s`` and then delivers its backlog. Each
  sample's values encode its sequence number, so every correction the robot applies is traced
  back to the moment it was sent: the age at which it was seen applied, and whether it was
  part of the backlog (older than the staleness timeout when it arrived).
* ``fuzz``: ``--messages`` hostile messages on the correction key (random bytes, truncations,
  extensions, wrong magic / version / kind / count / enum bytes, non-finite and out-of-range
  values; each invalid by the README's rules by construction) at 5 kHz; the daemon's own
  summary says how many it saw, rejected by reason, accepted, applied, and its tick timing.
* ``recording-kill``: a daemon recording an .rrd is SIGKILLed (``--runs`` times); the file is
  read back with Rerun's own Python reader (``rerun.chunk.RrdReader``) as the kill left it, and
  through Rerun's own decoder (``rerun rrd merge``, the viewer's); reported: up to which tick
  every per-tick entity is complete, and how much before the kill that is.
"""

from __future__ import annotations

import argparse
import logging
import random
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from statistics import median
from typing import Any

from robot_side.common.stats import percentiles
from robot_side.link.wire import WIRE_VERSION
from robot_side.link.transport import Keys, declare_correction_publisher, loopback_endpoint, make_config
from tools.bench.fault_rig import StateWatcher, intervening_for, start_daemon, start_teleop, zero_after
from tools.progress import progress
from tools.report import print_report
from tools.ops.scripted_session import free_tcp_port
from tools.bench.tcp_relay import TcpRelay

log = logging.getLogger("mrmc.bench.faults")

PROMISE_MS = 100.0
_HEADER = struct.Struct("<2sBBIq")
_CORRECTION = struct.Struct("<IIIBBBx")  # sender_id, session, buttons, deadman, space, n
# Link-stall values: channel 0 and 1 carry the sequence number in steps of this (rad), well
# inside the daemon's 0.5 rad clip.
_SEQ_STEP = 4e-4


def _wait_ticking(watcher: StateWatcher, daemon: Any, *, n: int = 25, timeout_s: float = 60.0) -> None:
    if not watcher.wait(lambda st: len(st) >= n or daemon.proc.poll() is not None, timeout_s=timeout_s) \
            or daemon.proc.poll() is not None:
        rc, _, err = daemon.stop()
        raise RuntimeError(f"the daemon never ticked (rc {rc}): {err[-2000:]}")


# -- teacher loss -------------------------------------------------------------------------
def teacher_loss(*, runs: int = 5, endpoint: str = "sim") -> dict[str, Any]:
    """SIGKILL / SIGSTOP a deadman-holding teleop; see the module docstring."""
    port = free_tcp_port()
    daemon = start_daemon(port, endpoint=endpoint)
    results: list[dict[str, Any]] = []
    teleop = None
    bar = progress(runs, "teacher loss")
    try:
        with StateWatcher(port) as watcher:
            _wait_ticking(watcher, daemon)
            for i in range(runs):
                sig = signal.SIGKILL if i % 2 == 0 else signal.SIGSTOP
                if teleop is None:
                    teleop = start_teleop(port)
                if not watcher.wait(lambda st: intervening_for(st, 10), timeout_s=30.0):
                    rc, _, err = teleop.stop()
                    teleop = None
                    raise RuntimeError(f"the scripted teacher never intervened (teleop rc {rc}): {err[-1500:]}")
                t_sig = time.monotonic_ns()
                teleop.send(sig)
                time.sleep(0.5)
                after = watcher.since(t_sig)
                first_zero = zero_after(after, t_sig)
                # Once zero, zero for the rest of the 0.5 s (no stale correction comes back).
                stays_zero = first_zero is not None and all(
                    s.zero_correction for s in after if s.t_recv_ns >= t_sig + first_zero * 1e6)
                run: dict[str, Any] = {"signal": signal.Signals(sig).name, "zero_after_ms": first_zero,
                                       "stays_zero": stays_zero}
                if sig == signal.SIGSTOP:
                    t_cont = time.monotonic_ns()
                    teleop.send(signal.SIGCONT)
                    resumed = watcher.wait(lambda st: any(s.intervening for s in st if s.t_recv_ns > t_cont),
                                           timeout_s=10.0)
                    t_res = next((s.t_recv_ns for s in watcher.since(t_cont) if s.intervening), None)
                    run["resumed"] = resumed
                    run["resumed_after_s"] = None if t_res is None else (t_res - t_cont) / 1e9
                else:
                    teleop.stop()
                    teleop = None
                results.append(run)
                bar.update()
    finally:
        bar.close()
        if teleop is not None:
            teleop.stop()
        rc, out, err = daemon.stop()
    summary = daemon.json_summary(out) or {}
    zeros = [r["zero_after_ms"] for r in results if r["zero_after_ms"] is not None]
    return {
        "scenario": "teacher-loss", "endpoint": endpoint, "runs": results,
        "zero_after_ms": {"median": median(zeros) if zeros else None, "max": max(zeros) if zeros else None},
        "all_within_promise": len(zeros) == len(results) and all(z < PROMISE_MS for z in zeros)
        and all(r["stays_zero"] for r in results),
        "all_resumed": all(r.get("resumed", True) for r in results),
        "daemon_exit_code": rc, "daemon_overruns": summary.get("overruns"),
        "daemon_rejected_by_reason": summary.get("rejected_by_reason"),
    }


# -- link stall ---------------------------------------------------------------------------
def _seq_values(seq: int) -> tuple[float, float, float, float]:
    return ((seq // 1000) % 1000 * _SEQ_STEP, seq % 1000 * _SEQ_STEP, 0.0, 0.0)


def _seq_of(action: tuple[float, ...]) -> int:
    return int(round(action[0] / _SEQ_STEP)) * 1000 + int(round(action[1] / _SEQ_STEP))


def _correction_bytes(seq: int, t_ns: int, sender: int, values: tuple[float, ...], deadman: bool) -> bytes:
    # The README's layout, written out: header, then the correction's fixed part and values.
    return (_HEADER.pack(b"MR", WIRE_VERSION, 1, seq & 0xFFFFFFFF, t_ns)
            + _CORRECTION.pack(sender, 1, 0, int(deadman), 0, len(values)) + struct.pack(f"<{len(values)}f", *values))


class _Streamer(threading.Thread):
    """A 1 kHz sender of sequence-coded corrections with the deadman held; remembers send times."""

    def __init__(self, session: Any, key: str, *, rate_hz: float = 1000.0) -> None:
        super().__init__(name="streamer", daemon=True)
        self.pub = declare_correction_publisher(session, key)
        self.period_s = 1.0 / rate_hz
        self.sent_ns: list[int] = []
        self.stop = threading.Event()

    def run(self) -> None:
        next_t = time.monotonic()
        seq = 0
        while not self.stop.is_set():
            t = time.monotonic_ns()
            self.sent_ns.append(t)
            self.pub.put(_correction_bytes(seq, t, 4242, _seq_values(seq), True))
            seq += 1
            next_t += self.period_s
            time.sleep(max(0.0, next_t - time.monotonic()))


def link_stall(*, stall_s: float = 2.0, endpoint: str = "standin", before_s: float = 1.5,
               after_s: float = 1.5) -> dict[str, Any]:
    """Stall the teacher's link, then deliver its backlog; see the module docstring."""
    import zenoh

    port = free_tcp_port()
    daemon = start_daemon(port, endpoint=endpoint)
    try:
        with StateWatcher(port) as watcher, TcpRelay(port) as relay:
            _wait_ticking(watcher, daemon)
            with zenoh.open(make_config(connect=[loopback_endpoint(relay.port)])) as session:
                streamer = _Streamer(session, Keys().correction)
                streamer.start()
                if not watcher.wait(lambda st: intervening_for(st, 10), timeout_s=20.0):
                    raise RuntimeError("the streamed corrections were never applied")
                time.sleep(before_s)
                t_stall = time.monotonic_ns()
                relay.stall()
                time.sleep(stall_s)
                t_resume = time.monotonic_ns()
                backlog_bytes = relay.resume()
                time.sleep(after_s)
                streamer.stop.set()
                streamer.join()
            states = list(watcher.states)
    finally:
        rc, out, err = daemon.stop()
    summary = daemon.json_summary(out) or {}
    sent = streamer.sent_ns
    applied = [(s, _seq_of(s.action)) for s in states if s.intervening and any(v != 0.0 for v in s.action)]
    traced = [(s, q, (s.t_recv_ns - sent[q]) / 1e6) for s, q in applied if 0 <= q < len(sent)]
    ages_ms = [age for _, _, age in traced]
    worst = max(traced, key=lambda x: x[2], default=None)
    # The backlog: samples sent during the stall that had waited longer than the promise when the
    # relay delivered them.
    backlog = [q for q, t in enumerate(sent) if t_stall <= t < t_resume - PROMISE_MS * 1e6]
    backlog_set = set(backlog)
    backlog_applied = sum(1 for _, q in applied if q in backlog_set)
    quiet = [s for s in states if t_stall + PROMISE_MS * 1e6 < s.t_recv_ns < t_resume]
    resumed = [s for s in states if s.t_recv_ns > t_resume and s.intervening]
    return {
        "scenario": "link-stall", "endpoint": endpoint, "stall_s": stall_s,
        "sent": len(sent), "backlog_samples": len(backlog), "backlog_bytes": backlog_bytes,
        "backlog_applied": backlog_applied,
        "applied_ticks": len(applied), "applied_age_ms": percentiles(ages_ms),
        "oldest_applied": None if worst is None else {
            "tick": worst[0].tick, "age_ms": worst[2], "sent_after_stall_ms": (sent[worst[1]] - t_stall) / 1e6,
            "seen_after_resume_ms": (worst[0].t_recv_ns - t_resume) / 1e6},
        "daemon_tick_work_ms": summary.get("tick_work_ms"), "daemon_period_error_ms": summary.get("period_error_ms"),
        "daemon_overruns": summary.get("overruns"),
        "intervening_during_stall": sum(s.intervening for s in quiet), "states_during_stall": len(quiet),
        "resumed_after_ms": None if not resumed else (resumed[0].t_recv_ns - t_resume) / 1e6,
        "daemon_rejected_by_reason": summary.get("rejected_by_reason"),
        "daemon_intake": summary.get("intake"), "daemon_exit_code": rc,
        # For the plot: when (s from the stall) each applied correction was seen, and its age.
        "trace": {"seen_s": [(st.t_recv_ns - t_stall) / 1e9 for st, _, _ in traced], "age_ms": ages_ms,
                  "resume_s": (t_resume - t_stall) / 1e9},
    }


# -- fuzz ---------------------------------------------------------------------------------
_NOT_ONE = tuple(v for v in range(256) if v != 1)
_OTHER_VERSIONS = tuple(v for v in range(256) if v != WIRE_VERSION)
MUTATIONS = ("random", "truncated", "extended", "magic", "version", "kind", "count", "deadman", "space",
             "non_finite", "range")


def hostile_message(rng: random.Random, kind: str) -> bytes:
    """A correction message that the README's rules reject, made so by construction (``kind``)."""
    n = rng.randint(1, 16)
    values = [rng.uniform(-2.0, 2.0) for _ in range(n)]
    deadman, space, magic, version, mkind = 1, 0, b"MR", WIRE_VERSION, 1
    if kind == "random":
        blob = rng.randbytes(rng.randint(0, 64))
        return blob if blob[:2] != b"MR" else b"XR" + blob[2:]
    if kind == "magic":
        magic = rng.randbytes(2)
        magic = magic if magic != b"MR" else b"MX"
    elif kind == "version":
        version = rng.choice(_OTHER_VERSIONS)
    elif kind == "kind":
        mkind = rng.choice(_NOT_ONE)
    elif kind == "deadman":
        deadman = rng.randint(2, 255)
    elif kind == "space":
        space = rng.randint(2, 255)
    elif kind == "non_finite":
        values[rng.randrange(n)] = rng.choice([float("nan"), float("inf"), float("-inf")])
    elif kind == "range":
        values[rng.randrange(n)] = rng.choice([-1, 1]) * rng.uniform(2.001, 1e30)
    count = n
    if kind == "count":
        count = rng.choice([c for c in range(256) if c != n])
    blob = (_HEADER.pack(magic, version, mkind, rng.getrandbits(32), time.monotonic_ns())
            + _CORRECTION.pack(rng.getrandbits(32), rng.getrandbits(32), 0, deadman, space, count)
            + struct.pack(f"<{n}f", *values))
    if kind == "truncated":
        return blob[:rng.randrange(len(blob))]
    if kind == "extended":
        return blob + rng.randbytes(rng.randint(1, 8))
    return blob


def fuzz(*, messages: int = 100_000, rate_hz: float = 5000.0, endpoint: str = "sim", seed: int = 0) -> dict[str, Any]:
    """Hostile messages on the correction key of a running daemon; see the module docstring."""
    import zenoh

    rng = random.Random(seed)
    port = free_tcp_port()
    daemon = start_daemon(port, endpoint=endpoint)
    by_kind = dict.fromkeys(MUTATIONS, 0)
    bar = progress(messages, "fuzz")
    try:
        with StateWatcher(port) as watcher:
            _wait_ticking(watcher, daemon)
            with zenoh.open(make_config(connect=[loopback_endpoint(port)])) as session:
                pub = declare_correction_publisher(session, Keys().correction)
                time.sleep(0.5)
                per_ms = rate_hz / 1000.0
                t0 = time.monotonic()
                sent = 0
                while sent < messages:
                    due = min(messages, int((time.monotonic() - t0) * 1000.0 * per_ms) + 1)
                    batch = due - sent
                    while sent < due:
                        kind = MUTATIONS[sent % len(MUTATIONS)]
                        pub.put(hostile_message(rng, kind))
                        by_kind[kind] += 1
                        sent += 1
                    if batch:
                        bar.update(batch)
                    time.sleep(0.001)
                send_s = time.monotonic() - t0
                time.sleep(0.5)
            states = list(watcher.states)
    finally:
        bar.close()
        rc, out, err = daemon.stop()
    summary = daemon.json_summary(out) or {}
    if not summary:
        log.error("the daemon printed no summary (rc %s): %s", rc, err[-2000:])
    intake = summary.get("intake", {})
    period_error = summary.get("period_error_ms", {})
    period_ms = 20.0
    return {
        "scenario": "fuzz", "endpoint": endpoint, "sent": messages, "sent_by_mutation": by_kind,
        "send_rate_hz": messages / send_s if send_s > 0 else None,
        "daemon_arrived": intake.get("arrived"), "daemon_accepted": intake.get("accepted"),
        "daemon_rejected_by_reason": summary.get("rejected_by_reason"), "daemon_overflow": intake.get("overflow"),
        "intervening_ticks": summary.get("intervening_ticks"), "corrected_ticks": summary.get("corrected_ticks"),
        "states_intervening": sum(s.intervening for s in states),
        "daemon_exit_code": rc, "daemon_crashed": rc != 0 or not summary,
        "ticks": summary.get("ticks"), "overruns": summary.get("overruns"),
        "period_error_ms": period_error,
        "overrun_beyond_2_periods": None if period_error.get("max") is None else period_error["max"] > 2 * period_ms,
        "tick_work_ms": summary.get("tick_work_ms"),
    }


# -- a killed daemon's recording ----------------------------------------------------------
# Entities the daemon logs on every tick (the others are absent on some ticks by design).
EVERY_TICK_ENTITIES = ("robot/timing", "robot/walk/phase", "robot/sensors/raw", "robot/sensors/smoothed",
                       "robot/action/model", "robot/action/command", "robot/joints/measured",
                       "robot/correction/applied", "robot/correction/joint_deltas", "robot/flags",
                       "robot/intake/counters")


def rerun_cli() -> str:
    """The ``rerun`` executable that ships with rerun-sdk (beside this Python's)."""
    import shutil

    beside = Path(sys.executable).with_name("rerun")
    found = str(beside) if beside.exists() else shutil.which("rerun")
    if found is None:
        raise RuntimeError("the rerun executable (rerun-sdk) is not installed")
    return found


def ticks_covered(path: Path) -> dict[str, int]:
    """Per every-tick entity, the newest tick in the file, read with Rerun's own ``RrdReader``."""
    import warnings

    from rerun.chunk import RrdReader

    newest: dict[str, int] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a footer-less file: rerun warns about the legacy scan
        for chunk in RrdReader(path).stream():
            entity = chunk.entity_path.lstrip("/")
            if entity not in EVERY_TICK_ENTITIES:
                continue
            batch = chunk.to_record_batch()
            if "tick" in batch.schema.names and batch.num_rows:
                newest[entity] = max(newest.get(entity, -1), max(batch.column("tick").to_pylist()))
    return newest


def recording_kill(*, runs: int = 3, endpoint: str = "standin", seconds_before: float = 3.0) -> dict[str, Any]:
    """SIGKILL a recording daemon; how much of the .rrd Rerun's own tools read back."""
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(runs):
            rrd = Path(tmp) / f"killed-{i}.rrd"
            port = free_tcp_port()
            daemon = start_daemon(port, endpoint=endpoint, record=rrd)
            try:
                with StateWatcher(port) as watcher:
                    _wait_ticking(watcher, daemon)
                    time.sleep(seconds_before)
                    daemon.send(signal.SIGKILL)
                    t_kill = time.monotonic_ns()
                    last = max((s for s in watcher.states if s.t_recv_ns <= t_kill), key=lambda s: s.tick)
            finally:
                daemon.stop()
            run: dict[str, Any] = {"bytes": rrd.stat().st_size, "last_tick_broadcast": last.tick}
            # Rerun's Python reader on the file as the kill left it ...
            try:
                direct = ticks_covered(rrd)
                run["rrd_reader_direct"] = True
            except RuntimeError as exc:
                direct, run["rrd_reader_direct"] = None, str(exc)[:200]
            # ... and Rerun's own decoder (the viewer's), through `rerun rrd merge`.
            merged = Path(tmp) / f"merged-{i}.rrd"
            proc = subprocess.run([rerun_cli(), "rrd", "merge", str(rrd), "-o", str(merged)],
                                  capture_output=True, text=True, timeout=60)
            run["rerun_merge_rc"] = proc.returncode
            covered = ticks_covered(merged) if proc.returncode == 0 else (direct or {})
            complete_to = min(covered.get(e, -1) for e in EVERY_TICK_ENTITIES)
            run["complete_to_tick"] = complete_to
            # Every tick up to complete_to is in the file; the kill came within a period of the
            # last broadcast tick's start.
            run["lost_before_kill_ms"] = (last.tick - complete_to) * 20.0 + (t_kill - last.t_recv_ns) / 1e6
            run["direct_matches_merged"] = direct == covered if direct is not None else None
            results.append(run)
    lost = [r["lost_before_kill_ms"] for r in results]
    return {"scenario": "recording-kill", "endpoint": endpoint, "runs": results,
            "lost_before_kill_ms": {"median": median(lost), "max": max(lost)}}


SCENARIOS = {"teacher-loss": teacher_loss, "link-stall": link_stall, "fuzz": fuzz, "recording-kill": recording_kill}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", choices=(*SCENARIOS, "all"), default="all",
                        help="which fault to stage (default all, one after the other)")
    parser.add_argument("--runs", type=int, default=5, help="teacher-loss: signals sent (alternately KILL, STOP)")
    parser.add_argument("--messages", type=int, default=100_000, help="fuzz: hostile messages sent")
    parser.add_argument("--stall-s", type=float, default=2.0, help="link-stall: how long the link stalls")
    parser.add_argument("--endpoint", default=None, help="the daemon's endpoint (default: sim; link-stall standin)")
    parser.add_argument("--out", type=Path, default=None, help="write faults.png here")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def _tables(results: dict[str, Any]) -> str:
    lines = []
    if "teacher-loss" in results:
        r = results["teacher-loss"]
        lines.append("teacher loss (signal -> zero correction on the state broadcast):")
        for run in r["runs"]:
            resumed = f", resumed after SIGCONT in {run['resumed_after_s']:.2f} s" if "resumed_after_s" in run \
                and run["resumed_after_s"] is not None else ""
            zero = "never" if run["zero_after_ms"] is None else f"{run['zero_after_ms']:.1f} ms"
            lines.append(f"  {run['signal']:<8} zero after {zero}{resumed}")
        lines.append(f"  within {PROMISE_MS:.0f} ms every time: {r['all_within_promise']}")
    if "link-stall" in results:
        r = results["link-stall"]
        age = r["applied_age_ms"]
        lines.append(f"link stall {r['stall_s']:g} s: {r['backlog_samples']} backlog samples, {r['backlog_applied']} "
                     f"applied; applied corrections' age p50 {age['p50']} ms, max {age['max']} ms; "
                     f"intervening during the stall {r['intervening_during_stall']}/{r['states_during_stall']}; "
                     f"rejected {r['daemon_rejected_by_reason']}")
    if "fuzz" in results:
        r = results["fuzz"]
        lines.append(f"fuzz: sent {r['sent']}, the daemon saw {r['daemon_arrived']}, accepted {r['daemon_accepted']}, "
                     f"intervening ticks {r['intervening_ticks']}, exit code {r['daemon_exit_code']}, "
                     f"period error max {r['period_error_ms'].get('max')} ms; rejected {r['daemon_rejected_by_reason']}")
    if "recording-kill" in results:
        r = results["recording-kill"]
        for run in r["runs"]:
            lines.append(f"recording kill: complete to tick {run['complete_to_tick']} of {run['last_tick_broadcast']} "
                         f"broadcast; lost {run['lost_before_kill_ms']:.0f} ms before the kill; Rerun's RrdReader on the "
                         f"file as left: {run['rrd_reader_direct']}; rerun rrd merge rc {run['rerun_merge_rc']}")
    return "\n".join(lines)


def plot(results: dict[str, Any], out: Path) -> Path:
    """One figure of what a person would look at: teacher-loss latencies, link-stall ages."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [k for k in ("teacher-loss", "link-stall") if k in results]
    fig, axes = plt.subplots(1, max(1, len(panels)), figsize=(6 * max(1, len(panels)), 4), squeeze=False)
    for ax, name in zip(axes[0], panels):
        r = results[name]
        if name == "teacher-loss":
            for i, run in enumerate(r["runs"]):
                if run["zero_after_ms"] is not None:
                    ax.bar(i, run["zero_after_ms"], color="C0" if run["signal"] == "SIGKILL" else "C1")
            ax.axhline(PROMISE_MS, color="red", ls="--", label=f"promise {PROMISE_MS:.0f} ms")
            ax.set_xticks(range(len(r["runs"])), [run["signal"] for run in r["runs"]], rotation=45)
            ax.set_ylabel("signal -> zero correction (ms)")
            ax.set_title("teacher loss")
        else:
            tr = r["trace"]
            ax.axvspan(0.0, tr["resume_s"], color="grey", alpha=0.3, label="link stalled")
            ax.plot(tr["seen_s"], tr["age_ms"], ".", ms=3, label="applied correction's age when seen")
            ax.axhline(PROMISE_MS, color="red", ls="--", label=f"promise {PROMISE_MS:.0f} ms")
            ax.set_xlabel("s from the stall")
            ax.set_ylabel("age (ms)")
            ax.set_title(f"link stall: {r['backlog_applied']} of {r['backlog_samples']} backlog samples applied")
        ax.legend(fontsize=8)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "faults.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main(args: argparse.Namespace) -> int:
    if args.runs < 1 or args.messages < 1 or not args.stall_s > 0:
        print("mrmc bench faults: --runs and --messages must be >= 1, --stall-s > 0", file=sys.stderr)
        return 2
    names = list(SCENARIOS) if args.scenario == "all" else [args.scenario]
    results: dict[str, Any] = {}
    for name in names:
        kwargs: dict[str, Any] = {}
        if args.endpoint:
            kwargs["endpoint"] = args.endpoint
        if name in ("teacher-loss", "recording-kill"):
            kwargs["runs"] = args.runs
        elif name == "fuzz":
            kwargs["messages"] = args.messages
        else:
            kwargs["stall_s"] = args.stall_s
        log.info("scenario %s", name)
        results[name] = SCENARIOS[name](**kwargs)
    if args.out is not None and any(k in results for k in ("teacher-loss", "link-stall")):
        results["plot"] = str(plot(results, args.out))
    print_report(_tables(results) + (f"\nplot: {results['plot']}" if "plot" in results else ""), results,
                 as_json=args.json)
    return 0
