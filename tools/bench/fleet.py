"""``mrmc bench fleet``: a team of robots through one Zenoh router, each with its own teacher.

For each team size N of ``--robots`` (e.g. ``1,2,4``), ``--repeats`` runs of: one router
(``mrmc router``, or ``zenohd`` where it is installed and ``--router`` allows it), N daemons
(``mrmc robot --robot nao1 .. naoN``, the stand-in or simulated endpoint) and N teachers
(``mrmc teleop --device scripted --script sine`` at ``--rate-hz``, teacher i for robot nao<i>),
every one a real process and a *client* of the router, on loopback.

The link is the secured one of ``mrmc keys init --router`` (made anew for each run): mutual
TLS, and the router's access control, in which each teacher may correct only its own robot
and an observer sees all. ``--plain`` runs the same team over plain TCP with no access control.
With N >= 2 a cross teacher joins (on by default with the secured link): teacher1's own
certificate streaming to nao2 with the deadman held, the samples a teacher sends for another
robot; the access control must refuse every one.

Measured from outside by an observer session (the observer's certificate: it receives every
robot's keys), stamping each sample in Zenoh's own receive thread on this host's monotonic
clock, per robot:

- loss: the share of its teacher's samples (the teacher's own count, with its closing release
  sample) that never reached the observer through the router; the robot's own count of accepted samples and sequence gaps
  beside it (from the daemon's ``--json`` summary);
- one-way latency teacher -> router -> observer, p50 / p99 (the same path as to the daemon);
- wrong-teacher ticks: state broadcasts in which the robot applied a correction (intervening)
  while the control lease was held by anyone but its own teacher, and every lease holder the
  daemon logged: both must name only its teacher;
- the daemon's tick: overruns, period error p99 (how many 50 Hz daemons this machine carries
  beside 1 kHz teachers), and the samples it refused as ``late`` (held up on the way: the
  fail-safe, a stale correction is never applied);

and the router's CPU over the teachers' stream (user + system seconds per wall second: 1.0 is
one core). Results per N are medians over the runs (latency, CPU) and worst cases (loss, wrong
ticks); ``--plot`` draws them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.common.stats import percentiles
from robot_side.link import wire
from robot_side.link.transport import DEFAULT_PREFIX, Keys, ZenohConfigError, load_config_file, make_config
from tools.bench.fault_rig import MrmcProcess, process_cpu_s
from tools.bench.transport import Received, stamper
from tools.ops.keys import init_team_keys
from tools.ops.scripted_session import free_tcp_port
from tools.progress import progress
from tools.report import print_report

log = logging.getLogger("mrmc.bench.fleet")

ROUTERS = ("auto", "mrmc", "zenohd")
# Sender ids the robots' state broadcasts name: teacher i is TEACHER_ID + i, the cross teacher CROSS_ID.
TEACHER_ID = 0x7EAC0000
CROSS_ID = 0xC0550001
OBSERVER = "observer"
_START_TIMEOUT_S = 90.0
# After the teachers end: wait for what is still on its way (a machine short of CPU queues the
# stream in the router and the sockets; congestion control BLOCK loses none of it) until every
# stream is whole, or nothing more arrived for _QUIET_S, at most _DRAIN_TIMEOUT_S.
_QUIET_S = 2.0
_DRAIN_TIMEOUT_S = 60.0
MAX_ROBOTS = 16


class FleetError(RuntimeError):
    """A part of the team did not start or ended early; the message says which."""


def robot_name(i: int) -> str:
    return f"nao{i}"


def teacher_name(i: int) -> str:
    return f"teacher{i}"


def parse_sizes(text: str) -> list[int]:
    """``"1,2,4"`` -> [1, 2, 4] (ValueError: not whole numbers in 1..MAX_ROBOTS)."""
    try:
        sizes = [int(part) for part in text.split(",")]
    except ValueError:
        raise ValueError(f"--robots {text!r}: team sizes separated by commas, e.g. 1,2,4") from None
    if not sizes or any(not 1 <= n <= MAX_ROBOTS for n in sizes):
        raise ValueError(f"--robots {text!r}: each team size must be in 1..{MAX_ROBOTS}")
    return sizes


def router_kind(choice: str) -> str:
    """The router a run uses: ``zenohd`` where installed (``auto``), else mrmc's own."""
    if choice == "zenohd" and shutil.which("zenohd") is None:
        raise ValueError("--router zenohd: zenohd is not installed (mrmc router needs nothing more)")
    if choice == "auto":
        return "zenohd" if shutil.which("zenohd") else "mrmc"
    return choice


@dataclasses.dataclass
class Link:
    """How each part of one run reaches the router: its arguments and the observer's configuration."""

    router_args: list[str]
    zenohd_config: Path
    robot_args: dict[str, list[str]]
    teacher_args: dict[str, list[str]]
    observer_config: Any
    secured: bool


def secured_link(folder: Path, n: int, prefix: str) -> Link:
    """``mrmc keys init --router`` for nao1..naoN, teacher i for nao<i>, one observer."""
    robots = [robot_name(i) for i in range(1, n + 1)]
    team = {teacher_name(i): robot_name(i) for i in range(1, n + 1)}
    issued = init_team_keys(folder / "keys", robots=robots, team=team, observers=[OBSERVER],
                            listen=f"tls/127.0.0.1:{free_tcp_port()}", prefix=prefix)
    return Link(router_args=["--zenoh-config", str(issued.router_config)], zenohd_config=issued.router_config,
                robot_args={r: ["--zenoh-config", str(p)] for r, p in issued.robot_configs.items()},
                teacher_args={t: ["--zenoh-config", str(issued.peer_configs[t])] for t in team},
                observer_config=load_config_file(issued.peer_configs[OBSERVER]), secured=True)


def plain_link(folder: Path, n: int) -> Link:
    """Plain TCP through the router: every part a client of ``tcp/127.0.0.1:PORT``, no access control."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    toml = folder / "client.toml"
    toml.write_text(f'[zenoh]\nmode = "client"\nlisten = []\nconnect = ["{endpoint}"]\n')
    zenohd = folder / "zenohd.json5"
    zenohd.write_text(json.dumps({"mode": "router", "listen": {"endpoints": [endpoint]},
                                  "scouting": {"multicast": {"enabled": False}},
                                  "transport": {"unicast": {"lowlatency": True, "qos": {"enabled": False}}}}))
    return Link(router_args=["--listen", endpoint], zenohd_config=zenohd,
                robot_args={robot_name(i): ["--config", str(toml)] for i in range(1, n + 1)},
                teacher_args={teacher_name(i): ["--mode", "client", "--connect", endpoint] for i in range(1, n + 1)},
                observer_config=make_config(connect=[endpoint], mode="client"), secured=False)


class Router:
    """The router process: ``mrmc router`` or ``zenohd``, with its CPU time readable."""

    def __init__(self, kind: str, link: Link) -> None:
        self.kind = kind
        if kind == "mrmc":
            self._mrmc: MrmcProcess | None = MrmcProcess(["router", *link.router_args], name="mrmc router")
            self.pid = self._mrmc.pid
            line = self._mrmc.proc.stdout.readline()  # its one line once it listens
            if not line.startswith("router "):
                rc, _, err = self._mrmc.stop()
                raise FleetError(f"mrmc router did not start (exit {rc}): {err.strip()[-300:]}")
        else:
            self._mrmc = None
            self._proc = subprocess.Popen(["zenohd", "-c", str(link.zenohd_config)], stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL)
            self.pid = self._proc.pid

    def cpu_s(self) -> float:
        return process_cpu_s(self.pid)

    def stop(self) -> None:
        if self._mrmc is not None:
            self._mrmc.stop()
        else:
            self._proc.send_signal(signal.SIGINT)
            try:
                self._proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()


class Observer:
    """A client session of the router that stamps every robot's teacher stream and records its states."""

    def __init__(self, conf: Any, robots: list[str], prefix: str, *, timeout_s: float) -> None:
        import zenoh

        deadline = time.monotonic() + timeout_s
        while True:  # a client opens only once its router answers (zenohd says nothing when it is up)
            try:
                self.session = zenoh.open(conf)
                break
            except zenoh.ZError as exc:
                if time.monotonic() > deadline:
                    raise FleetError(f"the observer reaches no router: {str(exc).split(' at /')[0]}") from None
                time.sleep(0.2)
        self.keys = {r: Keys(prefix, r) for r in robots}
        self.corrections = {r: Received([], []) for r in robots}
        self.states = {r: Received([], []) for r in robots}
        callback = zenoh.handlers.Callback
        self._subs = [self.session.declare_subscriber(k.correction, callback(stamper(self.corrections[r]),
                                                                             indirect=False))
                      for r, k in self.keys.items()]
        self._subs += [self.session.declare_subscriber(k.state, callback(stamper(self.states[r]), indirect=False))
                       for r, k in self.keys.items()]

    def wait_all_ticking(self, *, timeout_s: float, daemons: dict[str, MrmcProcess]) -> None:
        deadline = time.monotonic() + timeout_s
        while not all(self.states[r].payloads for r in self.keys):
            for name, d in daemons.items():
                if d.proc.poll() is not None:
                    rc, _, err = d.stop()
                    raise FleetError(f"the daemon of {name} ended before ticking (exit {rc}): {err.strip()[-300:]}")
            if time.monotonic() > deadline:
                silent = [r for r in self.keys if not self.states[r].payloads]
                raise FleetError(f"no state from {', '.join(silent)} through the router within {timeout_s:.0f} s")
            time.sleep(0.05)

    def drain(self, expected: dict[str, int], *, quiet_s: float, timeout_s: float) -> float:
        """Wait until each robot's stream holds ``expected`` samples, or none arrived for
        ``quiet_s``, or ``timeout_s``; returns the seconds waited."""
        t0 = time.monotonic()
        last, changed = -1, t0
        while time.monotonic() - t0 < timeout_s:
            counts = {r: len(rx.payloads) for r, rx in self.corrections.items()}
            if all(counts[r] >= n for r, n in expected.items()):
                break
            total = sum(counts.values())
            if total != last:
                last, changed = total, time.monotonic()
            elif time.monotonic() - changed >= quiet_s:
                break
            time.sleep(0.05)
        return time.monotonic() - t0

    def mark(self) -> dict[str, int]:
        """How many states each robot has broadcast so far (the measured window starts after them)."""
        return {r: len(rx.payloads) for r, rx in self.states.items()}

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self.session.close()


def stream_stats(rx: Received, sender_id: int) -> dict[str, Any]:
    """Distinct sequence numbers and one-way latencies (ms) of ``sender_id``'s samples in ``rx``."""
    seqs: set[int] = set()
    lat_ms: list[float] = []
    for t_ns, data in zip(list(rx.t_recv_ns), list(rx.payloads)):
        msg = wire.decode_correction(data)
        if msg.sender_id == sender_id:
            seqs.add(msg.sequence)
            lat_ms.append((t_ns - msg.t_send_mono_ns) / 1e6)
    first = min(seqs, default=None)
    # Samples lost after the first one arrived (a stream whose first samples left before the
    # router knew of any subscriber loses those only: they show as a late first sequence).
    missing = 0 if first is None else max(seqs) - first + 1 - len(seqs)
    return {"received": len(seqs), "first_sequence": first, "missing_after_first": missing,
            "latency_ms": percentiles(lat_ms)}


def state_stats(rx: Received, own: int, *, since: int, cross: int | None) -> dict[str, Any]:
    """What a robot's state broadcasts (from index ``since``) say of who corrected it."""
    intervening = wrong = cross_mentioned = cross_applied = 0
    holders: set[int] = set()
    for data in list(rx.payloads)[since:]:
        s = wire.decode_state(data)
        if s.holder_id is not None:
            holders.add(s.holder_id)
        if cross is not None and any(e.sender_id == cross for e in s.senders):
            cross_mentioned += 1
        if s.intervening:
            intervening += 1
            if s.holder_id != own:
                wrong += 1
                cross_applied += int(s.holder_id == cross)
    return {"intervening_ticks": intervening, "wrong_teacher_ticks": wrong, "holders": sorted(holders),
            "cross_mentioned_states": cross_mentioned, "cross_applied_ticks": cross_applied}


def robot_measures(robot: str, teacher_id: int, teacher_ended: tuple[int, str, str],
                   daemon_ended: tuple[int, str, str], observer: Observer, *, since: int,
                   cross: int | None) -> dict[str, Any]:
    """One robot's measures from its teacher's and its daemon's exit (code, stdout, stderr) and
    what the observer received (see the module docstring)."""
    rc, out, err = teacher_ended
    d_rc, d_out, d_err = daemon_ended
    teacher = MrmcProcess.json_summary(out) or {}
    summary = MrmcProcess.json_summary(d_out) or {}
    # The teacher's count, and the one release sample (zero, no deadman) it sends on the way out.
    sent = int(teacher["sent"]) + 1 if teacher else 0
    stream = stream_stats(observer.corrections[robot], teacher_id)
    states = state_stats(observer.states[robot], teacher_id, since=since, cross=cross)
    lease_holders = sorted({e["holder"] for e in summary.get("lease", {}).get("events", [])
                            if e.get("holder") is not None})
    intake = summary.get("intake", {})
    rejected = summary.get("rejected_by_reason", {})
    result = {
        "robot": robot, "teacher_id": teacher_id, "teacher_exit_code": rc, "daemon_exit_code": d_rc,
        "sent": sent, "received": stream["received"], "first_sequence": stream["first_sequence"],
        "missing_after_first": stream["missing_after_first"],
        "loss": (1.0 - stream["received"] / sent) if sent else None,
        "latency_ms": stream["latency_ms"],
        "robot_accepted": intake.get("accepted"), "robot_gaps": intake.get("gaps"),
        "robot_rejected_late": rejected.get("late", 0), "robot_rejected_by_reason": rejected,
        **{k: v for k, v in states.items() if not k.startswith("cross")},
        "lease_holders": lease_holders, "wrong_lease_holders": [h for h in lease_holders if h != teacher_id],
        "overruns": summary.get("overruns"), "late": summary.get("late"), "ticks": summary.get("ticks"),
        "period_error_ms": summary.get("period_error_ms", {}),
        "teacher_late": teacher.get("late"), "teacher_overruns": teacher.get("overruns"),
        "errors": [] if teacher and summary else [f"{robot}: no --json summary (teacher exit {rc}, daemon exit "
                                                  f"{d_rc}): {(err or d_err).strip()[-300:]}"],
    }
    if cross is not None:
        result["cross"] = {"robot_mentions_it": states["cross_mentioned_states"],
                           "applied_ticks": states["cross_applied_ticks"]}
    return result


def _cpu_shares(parts: dict[str, Any], *, start: float, end: float) -> dict[str, float]:
    """Each part's CPU seconds per wall second between the monotonic times ``start`` and ``end``
    (1.0 is one core), read from ``cpu_s()``; ``"observer"``: this process (the observer's stamping)."""
    time.sleep(max(0.0, start - time.monotonic()))
    t_a, own_a = time.monotonic(), time.process_time()
    before = {name: p.cpu_s() for name, p in parts.items()}
    time.sleep(max(0.1, end - time.monotonic()))
    t_b, own_b = time.monotonic(), time.process_time()
    shares = {name: (p.cpu_s() - before[name]) / (t_b - t_a) for name, p in parts.items()}
    shares["observer"] = (own_b - own_a) / (t_b - t_a)
    return shares


def _teacher(name: str, robot: str, sender_id: int, link_args: list[str], *, seconds: float, rate_hz: float,
             prefix: str, patient: bool = False) -> MrmcProcess:
    args = ["teleop", "--device", "scripted", "--script", "sine", "--robot", robot, "--prefix", prefix,
            "--sender-id", str(sender_id), "--rate-hz", f"{rate_hz:g}", "--seconds", f"{seconds:g}",
            "--view", "none", "--json", *link_args]
    if patient:
        # The cross teacher hears nothing from a robot not its own (on the secured link): it streams on.
        args += ["--wait-robot-s", "0", "--refused-s", "0"]
    return MrmcProcess(args, name=f"mrmc teleop ({name})")


def run_team(n: int, *, seconds: float = 10.0, endpoint: str = "standin", secured: bool = True,
             cross_teacher: bool | None = None, router: str = "auto", rate_hz: float = 1000.0,
             prefix: str = DEFAULT_PREFIX) -> dict[str, Any]:
    """One run of a team of ``n`` robots (see the module docstring); the per-robot measures."""
    kind = router_kind(router)
    cross = (secured if cross_teacher is None else cross_teacher) and n >= 2
    robots = [robot_name(i) for i in range(1, n + 1)]
    own = {robot_name(i): TEACHER_ID + i for i in range(1, n + 1)}
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="mrmc-fleet-") as tmp:
        link = secured_link(Path(tmp), n, prefix) if secured else plain_link(Path(tmp), n)
        the_router = Router(kind, link)
        daemons: dict[str, MrmcProcess] = {}
        teachers: dict[str, MrmcProcess] = {}
        observer = None
        try:
            observer = Observer(link.observer_config, robots, prefix, timeout_s=_START_TIMEOUT_S)
            for r in robots:
                daemons[r] = MrmcProcess(["robot", "--robot", r, "--endpoint", endpoint, "--json",
                                          *link.robot_args[r]], name=f"mrmc robot ({r})")
            observer.wait_all_ticking(timeout_s=_START_TIMEOUT_S, daemons=daemons)
            since = observer.mark()
            cpu0, t0 = the_router.cpu_s(), time.monotonic()
            for i, r in enumerate(robots, 1):
                teachers[r] = _teacher(teacher_name(i), r, own[r], link.teacher_args[teacher_name(i)],
                                       seconds=seconds, rate_hz=rate_hz, prefix=prefix)
            if cross:
                teachers["cross"] = _teacher("cross", robots[1], CROSS_ID, link.teacher_args[teacher_name(1)],
                                             seconds=seconds, rate_hz=rate_hz, prefix=prefix, patient=True)
            # Each part's CPU while every teacher streams (from 1 s in to 0.5 s before the end).
            parts = {"router": the_router, **{f"daemon {r}": d for r, d in daemons.items()},
                     **{f"teacher {r}": t for r, t in teachers.items()}}
            cpu_share = _cpu_shares(parts, start=t0 + 1.0, end=t0 + seconds - 0.5) if seconds >= 2.5 else {}
            for name, t in teachers.items():
                try:
                    t.proc.wait(timeout=seconds + _START_TIMEOUT_S)
                except subprocess.TimeoutExpired:
                    pass
            cpu1, t1 = the_router.cpu_s(), time.monotonic()
            ended = {name: t.stop() for name, t in teachers.items()}
            expected = {r: int((MrmcProcess.json_summary(ended[r][1]) or {}).get("sent", -1)) + 1 for r in robots}
            drain_s = observer.drain(expected, quiet_s=_QUIET_S, timeout_s=_DRAIN_TIMEOUT_S)
            summaries = {r: d.stop() for r, d in daemons.items()}
        finally:
            for p in (*teachers.values(), *daemons.values()):
                if p.proc.poll() is None:
                    p.stop()
            if observer is not None:
                observer.close()
            the_router.stop()
    cross_result = None
    per_robot = []
    for r in robots:
        target = cross and r == robots[1]
        result = robot_measures(r, own[r], ended[r], summaries[r], observer, since=since[r],
                                cross=CROSS_ID if target else None)
        per_robot.append(result)
        if target:
            c_rc, c_out, _ = ended["cross"]
            c = MrmcProcess.json_summary(c_out) or {}
            cross_result = {"teacher": teacher_name(1), "certificate": teacher_name(1) if secured else None,
                            "robot": r, "sent": int(c["sent"]) + 1 if c else 0, "exit_code": c_rc,
                            "through_router": stream_stats(observer.corrections[r], CROSS_ID)["received"],
                            **result.pop("cross"),
                            "robot_refused_not_lease_holder": result["robot_rejected_by_reason"].get(
                                "not_lease_holder", 0)}
    wall_s = t1 - t0
    return {"robots": n, "router": kind, "secured": link.secured, "endpoint": endpoint, "seconds": seconds,
            "rate_hz": rate_hz, "per_robot": per_robot, "router_cpu_s": cpu1 - cpu0, "stream_wall_s": wall_s,
            "drain_s": drain_s, "cpu_share": cpu_share,
            "router_cpu_share": (cpu1 - cpu0) / wall_s if wall_s > 0 else None,
            "cross": cross_result,
            "load_avg_1min": [load_before, os.getloadavg()[0]]}


def _median(values: list[float | None]) -> float | None:
    finite = [v for v in values if v is not None]
    return float(np.median(finite)) if finite else None


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """One team size's runs: per robot the worst loss and wrong ticks, the median latencies."""
    n = runs[0]["robots"]
    robots = []
    for i in range(n):
        rs = [run["per_robot"][i] for run in runs]
        robots.append({
            "robot": rs[0]["robot"],
            "loss_max": max((r["loss"] for r in rs if r["loss"] is not None), default=None),
            "sent": [r["sent"] for r in rs], "received": [r["received"] for r in rs],
            "latency_ms_p50_median": _median([r["latency_ms"]["p50"] for r in rs]),
            "latency_ms_p99_median": _median([r["latency_ms"]["p99"] for r in rs]),
            "latency_ms_p99": [r["latency_ms"]["p99"] for r in rs],
            "wrong_teacher_ticks": sum(r["wrong_teacher_ticks"] for r in rs),
            "wrong_lease_holders": sorted({h for r in rs for h in r["wrong_lease_holders"]}),
            "intervening_ticks": [r["intervening_ticks"] for r in rs],
            "robot_gaps": [r["robot_gaps"] for r in rs],
            "robot_rejected_late": [r["robot_rejected_late"] for r in rs],
            "ticks": [r["ticks"] for r in rs],
            "overruns": [r["overruns"] for r in rs],
            "period_error_ms_p99_median": _median([r["period_error_ms"].get("p99") for r in rs]),
        })
    crosses = [run["cross"] for run in runs if run["cross"] is not None]
    return {
        "robots": n, "runs": len(runs), "per_robot": robots,
        "router_cpu_share_median": _median([run["router_cpu_share"] for run in runs]),
        "cross": None if not crosses else {
            "sent": [c["sent"] for c in crosses], "through_router": [c["through_router"] for c in crosses],
            "robot_mentions_it": [c["robot_mentions_it"] for c in crosses],
            "applied_ticks": sum(c["applied_ticks"] for c in crosses)},
        "errors": [e for run in runs for r in run["per_robot"] for e in r["errors"]],
        "load_avg_1min": [run["load_avg_1min"] for run in runs],
        "drain_s": [run["drain_s"] for run in runs],
        # Per kind of part, the median over runs of its parts' mean share of one core.
        "cpu_share_median": {kind: _median([float(np.mean([v for k, v in run["cpu_share"].items()
                                                           if k.split()[0] == kind])) for run in runs
                                            if any(k.split()[0] == kind for k in run["cpu_share"])])
                             for kind in ("router", "daemon", "teacher", "observer")},
    }


def run(sizes: list[int], *, repeats: int = 3, **team: Any) -> dict[str, Any]:
    """``repeats`` runs of each team size, sizes interleaved (each round runs every size once)."""
    runs: dict[int, list[dict[str, Any]]] = {n: [] for n in sizes}
    with progress(repeats * len(sizes), "fleet") as bar:
        for _ in range(repeats):
            for n in sizes:
                runs[n].append(run_team(n, **team))
                bar.update()
    first = runs[sizes[0]][0]
    return {"router": first["router"], "secured": first["secured"], "endpoint": first["endpoint"],
            "seconds": first["seconds"], "rate_hz": first["rate_hz"], "repeats": repeats,
            "cpus": os.cpu_count(), "teams": [summarise(runs[n]) for n in sizes],
            "runs": [r for n in sizes for r in runs[n]]}


def _f(v: float | None, fmt: str = ".3f") -> str:
    return "n/a" if v is None else format(v, fmt)


def tables(result: dict[str, Any]) -> str:
    link = "mutual TLS + access control" if result["secured"] else "plain TCP, no access control"
    lines = [f"{result['router']} router, {link}; endpoint {result['endpoint']}, teachers at "
             f"{result['rate_hz']:g} Hz for {result['seconds']:g} s; medians of {result['repeats']} runs "
             f"(loss and wrong ticks: worst / total; sent/s: the teacher's own rate)",
             f"{'N':>2} {'robot':<6} {'sent/s':>7} {'loss':>8} {'p50 ms':>8} {'p99 ms':>8} {'wrong':>6} {'interv.':>8} "
             f"{'gaps':>5} {'late':>6} {'overruns':>9} {'tick err p99':>12} {'router CPU':>10}"]
    for team in result["teams"]:
        for i, r in enumerate(team["per_robot"]):
            cpu = _f(team["router_cpu_share_median"], ".1%") if i == 0 else ""
            rate = _median([sent / result["seconds"] for sent in r["sent"]])
            lines.append(f"{team['robots']:>2} {r['robot']:<6} {_f(rate, '.0f'):>7} {_f(r['loss_max'], '.4%'):>8} "
                         f"{_f(r['latency_ms_p50_median']):>8} {_f(r['latency_ms_p99_median']):>8} "
                         f"{r['wrong_teacher_ticks']:>6} {min(r['intervening_ticks']):>8} "
                         f"{max(g or 0 for g in r['robot_gaps']):>5} {max(r['robot_rejected_late']):>6} "
                         f"{max(o or 0 for o in r['overruns']):>9} "
                         f"{_f(r['period_error_ms_p99_median'], '.2f'):>12} {cpu:>10}")
        c = team["cross"]
        if c is not None:
            lines.append(f"   cross teacher (teacher1's {'certificate' if result['secured'] else 'link'} -> nao2): "
                         f"sent {c['sent']}, through the router {c['through_router']}, named in nao2's state "
                         f"{c['robot_mentions_it']}, applied {c['applied_ticks']} ticks")
        cpu = team["cpu_share_median"]
        if any(v is not None for v in cpu.values()):
            lines.append("   CPU while streaming (share of one core, each): " + ", ".join(
                f"{kind} {_f(v, '.1%')}" for kind, v in cpu.items()))
        lines.append(f"   load average (1 min) at the runs' starts {', '.join(f'{a:.1f}' for a, _ in team['load_avg_1min'])}; "
                     f"drained {', '.join(f'{d:.1f}' for d in team['drain_s'])} s after the teachers ended")
        for e in team["errors"]:
            lines.append(f"   error: {e}")
    return "\n".join(lines)


def plot(result: dict[str, Any], out: Path) -> Path:
    """Latency per robot against the team size, and the router's CPU and the daemons' tick error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (lat, cost) = plt.subplots(1, 2, figsize=(11, 4))
    sizes = [t["robots"] for t in result["teams"]]
    for q, marker in (("p50", "o"), ("p99", "s")):
        xs = [t["robots"] for t in result["teams"] for _ in t["per_robot"]]
        ys = [r[f"latency_ms_{q}_median"] for t in result["teams"] for r in t["per_robot"]]
        lat.plot(xs, ys, marker, alpha=0.6, label=f"{q} per robot")
        lat.plot(sizes, [_median([r[f"latency_ms_{q}_median"] for r in t["per_robot"]]) for t in result["teams"]],
                 "-", color=lat.lines[-1].get_color())
    lat.set_xlabel("robots through the router")
    lat.set_ylabel("teacher -> router -> observer, one way (ms)")
    lat.set_yscale("log")
    lat.set_xticks(sizes)
    wrong = sum(r["wrong_teacher_ticks"] for t in result["teams"] for r in t["per_robot"])
    worst = max((r["loss_max"] or 0.0 for t in result["teams"] for r in t["per_robot"]), default=0.0)
    lat.set_title(f"worst loss {worst:.3%}, wrong-teacher ticks {wrong}")
    lat.legend(fontsize=8)
    cost.plot(sizes, [100 * (t["router_cpu_share_median"] or 0.0) for t in result["teams"]], "o-",
              label="router CPU (% of one core)")
    cost.plot(sizes, [_median([r["period_error_ms_p99_median"] for r in t["per_robot"]]) for t in result["teams"]],
              "s-", label="daemon tick error p99 (ms)")
    cost.axhline(20.0, color="grey", ls="--", lw=1, label="one tick (20 ms)")
    cost.set_xlabel("robots through the router")
    cost.set_ylabel("% of one core / ms")
    cost.set_xticks(sizes)
    cost.set_title(f"{result['router']} router, {'TLS + access control' if result['secured'] else 'plain TCP'}, "
                   f"{result['cpus']} CPUs")
    cost.legend(fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robots", default="1,2,4", help="team sizes to run, comma-separated (default 1,2,4)")
    parser.add_argument("--seconds", type=float, default=10.0, help="each teacher's stream, per run (default 10)")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each team size (default 3)")
    parser.add_argument("--endpoint", choices=("standin", "sim"), default="standin",
                        help="the daemons' endpoint (default standin; sim: one PyBullet Nao per daemon)")
    parser.add_argument("--plain", action="store_true",
                        help="plain TCP through the router, no certificates and no access control")
    parser.add_argument("--cross-teacher", action=argparse.BooleanOptionalAction, default=None,
                        help="with 2+ robots, teacher1 also streams to nao2 (default: on with the secured link)")
    parser.add_argument("--router", choices=ROUTERS, default="auto",
                        help="auto: zenohd where it is installed, else mrmc router (default auto)")
    parser.add_argument("--rate-hz", type=float, default=1000.0, help="each teacher's samples per second (default 1000)")
    parser.add_argument("--plot", metavar="OUT.png", type=Path, default=None, help="draw the results here")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    try:
        sizes = parse_sizes(args.robots)
        if not args.seconds > 0 or args.repeats < 1 or not args.rate_hz > 0:
            raise ValueError("--seconds and --rate-hz must be > 0, --repeats >= 1")
        router_kind(args.router)
    except ValueError as exc:
        print(f"mrmc bench fleet: {exc}", file=sys.stderr)
        return 2
    try:
        result = run(sizes, repeats=args.repeats, seconds=args.seconds, endpoint=args.endpoint,
                     secured=not args.plain, cross_teacher=args.cross_teacher, router=args.router,
                     rate_hz=args.rate_hz)
    except (FleetError, ZenohConfigError) as exc:
        print(f"mrmc bench fleet: {exc}", file=sys.stderr)
        return 1
    if args.plot is not None:
        result["plot"] = str(plot(result, args.plot))
    print_report(tables(result) + (f"\nplot: {result['plot']}" if "plot" in result else ""), result,
                 as_json=args.json)
    return 0
