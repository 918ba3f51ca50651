"""Real processes for network-fault benchmarks and tests: a daemon, a teleop, a state watcher.

``mrmc bench faults`` and the network-fault tests use these to put the stack in the
situations a real deployment meets (a teleop killed or hung, a daemon restarted, a stalled
link): every part is a real ``mrmc`` process or a real Zenoh session on loopback, and what
the robot did is read from the outside, from its state broadcast, as a teacher would see it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robot_side.link import wire
from robot_side.link.transport import Keys, loopback_endpoint, make_config

REPO = Path(__file__).resolve().parents[2]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH", "")) if p)
    return env


@dataclass(frozen=True)
class ObservedState:
    """One robot state as a watcher received it (its own monotonic clock, ns)."""

    t_recv_ns: int
    tick: int
    intervening: bool
    action: tuple[float, ...]

    @property
    def zero_correction(self) -> bool:
        return not self.intervening and all(v == 0.0 for v in self.action)


class StateWatcher:
    """A Zenoh session that connects to a daemon and records its state broadcasts."""

    def __init__(self, port: int, keys: Keys | None = None) -> None:
        import zenoh

        self.keys = keys or Keys()
        self._session = zenoh.open(make_config(connect=[loopback_endpoint(port)]))
        self.states: list[ObservedState] = []
        self._sub = self._session.declare_subscriber(self.keys.state, self._on_state)

    def _on_state(self, sample: Any) -> None:
        t = time.monotonic_ns()
        try:
            s = wire.decode_state(sample.payload.to_bytes())
        except wire.WireError:
            return
        self.states.append(ObservedState(t, s.tick, s.intervening, tuple(s.action)))

    def wait(self, predicate, *, timeout_s: float, poll_s: float = 0.005) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate(self.states):
                return True
            time.sleep(poll_s)
        return predicate(self.states)

    def since(self, t_ns: int) -> list[ObservedState]:
        return [s for s in list(self.states) if s.t_recv_ns > t_ns]

    def close(self) -> None:
        try:
            self._sub.undeclare()
        finally:
            self._session.close()

    def __enter__(self) -> StateWatcher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MrmcProcess:
    """An ``mrmc`` subcommand as a child process; stdout kept (a --json summary), stderr to a file."""

    def __init__(self, args: list[str], *, name: str) -> None:
        self.name = name
        self._err = tempfile.TemporaryFile("w+")
        self.proc = subprocess.Popen([sys.executable, "-m", "tools.cli", *args], cwd=REPO, env=_env(),
                                     stdout=subprocess.PIPE, stderr=self._err, text=True)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def send(self, sig: int) -> None:
        os.kill(self.proc.pid, sig)

    def cpu_s(self) -> float:
        """CPU seconds it has used so far (user + system, all its threads; 0 once it is gone)."""
        return process_cpu_s(self.proc.pid)

    def stop(self, sig: int = signal.SIGINT, *, timeout_s: float = 60.0) -> tuple[int, str, str]:
        """Signal it (SIGCONT first, in case it was stopped), wait; (rc, stdout, stderr)."""
        if self.proc.poll() is None:
            try:
                os.kill(self.proc.pid, signal.SIGCONT)
                os.kill(self.proc.pid, sig)
            except ProcessLookupError:
                pass
        try:
            out, _ = self.proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        self._err.seek(0)
        err = self._err.read()
        self._err.close()
        return self.proc.returncode, out or "", err

    @staticmethod
    def json_summary(out: str) -> dict[str, Any] | None:
        """The last JSON object line of a command's stdout (its ``--json`` summary), or None."""
        lines = [ln for ln in out.splitlines() if ln.startswith("{")]
        return json.loads(lines[-1]) if lines else None


def process_cpu_s(pid: int) -> float:
    """CPU seconds (user + system, every thread) process ``pid`` used so far, from ``/proc/PID/stat``
    (0.0 when it is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            stat = fh.read()
    except OSError:
        return 0.0
    # Fields after the command name (which may hold spaces): state is field 3, utime 14, stime 15.
    fields = stat[stat.rindex(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def start_daemon(port: int, *, endpoint: str = "standin", seconds: float | None = None,
                 record: Path | None = None, config: Path | None = None) -> MrmcProcess:
    args = ["robot", "--endpoint", endpoint, "--listen", loopback_endpoint(port), "--json"]
    if seconds is not None:
        args += ["--seconds", str(seconds)]
    if record is not None:
        args += ["--record", str(record)]
    if config is not None:
        args += ["--config", str(config)]
    return MrmcProcess(args, name="mrmc robot")


def start_teleop(port: int, *, script: str = "sine", extra: list[str] | None = None) -> MrmcProcess:
    args = ["teleop", "--device", "scripted", "--script", script, "--connect", loopback_endpoint(port),
            "--view", "none", "--json", *(extra or [])]
    return MrmcProcess(args, name="mrmc teleop")


def intervening_for(states: list[ObservedState], n: int) -> bool:
    """The newest ``n`` states all say the teacher is intervening."""
    return len(states) >= n and all(s.intervening for s in states[-n:])


def zero_after(states: list[ObservedState], t_ns: int) -> float | None:
    """ms from ``t_ns`` to the first observed state with zero correction after it (None: none yet)."""
    for s in states:
        if s.t_recv_ns > t_ns and s.zero_correction:
            return (s.t_recv_ns - t_ns) / 1e6
    return None
