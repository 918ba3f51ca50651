"""Nothing mrmc starts listens beyond loopback unless asked (README "What listens where").

Each long-running command runs briefly as its own process, in parallel, with its defaults
except the port numbers (moved to free ports: the address of each default is kept, so other
runs and tests on this machine do not collide). Its listening sockets, and its children's
(the guard beside the daemon, the web viewer's ``rerun``, the demo's teacher, the benches'
servers; two benches' servers are started as the bench starts them, see below), are read while it runs: TCP sockets in LISTEN and unconnected UDP sockets from
``/proc/net/{tcp,tcp6,udp,udp6}``, matched to the processes' own socket inodes through
``/proc/PID/fd``. Every one must be on loopback; with ``--bind 0.0.0.0`` the web viewer's
two ports (and nothing else) move to every interface, with one line saying so.
"""

from __future__ import annotations

import os
import signal
import socket
import struct
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from robot_side.config import load_config
from robot_side.link.transport import DEFAULT_PORT, loopback_endpoint
from tests.conftest import free_tcp_port
from tools.bench.viewer import start_receiver

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc (Linux)")

REPO = Path(__file__).resolve().parents[2]
_TABLES = (("tcp", socket.AF_INET, "0A"), ("tcp6", socket.AF_INET6, "0A"),  # 0A: LISTEN
           ("udp", socket.AF_INET, "07"), ("udp6", socket.AF_INET6, "07"))  # 07: unconnected (receives from anyone)
_POLL_S = 0.1


@dataclass(frozen=True)
class Listener:
    proto: str
    host: str
    port: int

    @property
    def on_loopback(self) -> bool:
        return self.host in ("127.0.0.1", "::1") or self.host.startswith("127.")


def _decode(hex_address: str, family: int) -> tuple[str, int]:
    """``/proc/net``'s ``0100007F:1F90`` -> ("127.0.0.1", 8080): 32-bit words in host byte order."""
    ip, port = hex_address.split(":")
    raw = struct.pack(f"={len(ip) // 8}I", *(int(ip[i:i + 8], 16) for i in range(0, len(ip), 8)))
    return socket.inet_ntop(family, raw), int(port, 16)


def _listeners_by_inode() -> dict[int, Listener]:
    out: dict[int, Listener] = {}
    for table, family, state in _TABLES:
        try:
            lines = Path(f"/proc/net/{table}").read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if cols[3] == state:
                host, port = _decode(cols[1], family)
                out[int(cols[9])] = Listener(table, host, port)
    return out


def _children() -> dict[int, list[int]]:
    kids: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            ppid = int(stat.rpartition(")")[2].split()[1])
            kids.setdefault(ppid, []).append(int(entry))
    return kids


def _tree(pid: int, kids: dict[int, list[int]]) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo.extend(kids.get(p, ()))
    return out


def _socket_inodes(pid: int) -> set[int]:
    inodes = set()
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return inodes
    for fd in fds:
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    return inodes


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


@dataclass
class Command:
    """One ``mrmc`` command line (or python's own arguments), started and watched: what it
    listened on, what ran under it."""

    name: str
    argv: list[str]
    expect_ports: tuple[int, ...] = ()       # ports it must have served (it really ran)
    listens: bool = True                     # False: a client, it must listen on nothing
    python: bool = False                     # argv is python's own (not mrmc's)
    seen: set[Listener] = field(default_factory=set)
    descendants: set[str] = field(default_factory=set)
    proc: subprocess.Popen | None = None
    rc: int | None = None
    started_s: float = 0.0
    ended_s: float | None = None  # seconds from start to exit, as watched

    def start(self, tmp: Path) -> None:
        self.err_path = tmp / f"{self.name}.err"
        self.started_s = time.monotonic()
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
               "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
        argv = self.argv if self.python else ["-m", "tools.cli", *self.argv]
        with self.err_path.open("w") as err:
            self.proc = subprocess.Popen([sys.executable, *argv], cwd=tmp, env=env,
                                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err)

    @property
    def stderr(self) -> str:
        return self.err_path.read_text(errors="replace")

    def report(self) -> str:
        return f"{self.name} (rc {self.rc}, {self.ended_s} s): {sorted(map(str, self.seen))}\n{self.stderr[-1500:]}"


def watch(commands: list[Command], *, background: tuple[Command, ...] = (), timeout_s: float) -> None:
    """Poll the process trees until every one of ``commands`` has ended, then SIGINT the
    ``background`` servers and poll until they end too (all SIGINT at ``timeout_s``, SIGKILL 20 s later)."""
    deadline = time.monotonic() + timeout_s
    interrupted_at = None
    while True:
        kids, by_inode = _children(), _listeners_by_inode()
        alive = [c for c in [*commands, *background] if c.proc.poll() is None]
        for c in alive:
            for pid in _tree(c.proc.pid, kids):
                if pid != c.proc.pid:
                    c.descendants.add(_cmdline(pid))
                c.seen.update(by_inode[i] for i in _socket_inodes(pid) if i in by_inode)
        if not alive:
            break
        now = time.monotonic()
        for c in [*commands, *background]:
            if c.proc.poll() is not None and c.ended_s is None:
                c.ended_s = now - c.started_s
        if interrupted_at is None and (now > deadline or all(c.proc.poll() is not None for c in commands)):
            for c in alive:
                c.proc.send_signal(signal.SIGINT)
            interrupted_at = now
        elif interrupted_at is not None and now > interrupted_at + 20:
            for c in alive:
                c.proc.kill()
        time.sleep(_POLL_S)
    for c in [*commands, *background]:
        c.rc = c.proc.wait()


def _moved(endpoint: str, port: int) -> str:
    """``endpoint`` (a command's default) on another port: its address is what is under test."""
    return f"{endpoint.rpartition(':')[0]}:{port}"


def _wait_listening(port: int, proc: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise AssertionError(f"nothing listened on {port} within {timeout_s} s")


def test_every_server_mrmc_starts_listens_on_loopback_by_default(tmp_path):
    robot_default = load_config(None).zenoh.listen[0]      # the daemon's [zenoh] listen
    tool_default = loopback_endpoint(DEFAULT_PORT)          # router's and task's default
    naoqi, z_robot, z_naoqi, z_task, z_router, z_record = (free_tcp_port() for _ in range(6))
    web, grpc, task_web, task_grpc, demo_web, demo_grpc = (free_tcp_port() for _ in range(6))
    rrd = tmp_path / "session.rrd"

    # First the simulated Nao (the NAOqi daemon and its guard need it) and a recording for bench reader.
    sim = Command("sim naoqi", ["sim", "naoqi", "--port", str(naoqi), "--seconds", "40"], (naoqi,))
    record = Command("robot --record", ["robot", "--endpoint", "standin", "--seconds", "0.5", "--record", str(rrd),
                                        "--listen", _moved(robot_default, z_record)], (z_record,))
    for c in (sim, record):
        c.start(tmp_path)
    # bench viewer's server, started as the bench starts it (its three sessions one after another
    # would make this test three times longer; the daemon's --rerun-url connects out).
    receiver = Command("bench viewer's receiver", [], (receiver_port := free_tcp_port(),))
    receiver.started_s, receiver.proc = time.monotonic(), start_receiver(receiver_port, tmp_path / "received.rrd")
    receiver.err_path = tmp_path / "receiver.err"
    receiver.err_path.write_text("")
    watch([record], timeout_s=60)
    _wait_listening(naoqi, sim.proc, 60)

    commands = [
        Command("robot --serve-web", ["robot", "--endpoint", "standin", "--seconds", "6", "--serve-web",
                                      "--web-port", str(web), "--grpc-port", str(grpc),
                                      "--listen", _moved(robot_default, z_robot)], (z_robot, web, grpc)),
        Command("robot naoqi + guard", ["robot", "--endpoint", f"naoqi://127.0.0.1:{naoqi}", "--seconds", "6",
                                        "--listen", _moved(robot_default, z_naoqi)], (z_naoqi,)),
        Command("teleop --view window", ["teleop", "--device", "scripted", "--seconds", "4", "--view", "window",
                                         "--connect", loopback_endpoint(z_robot)], listens=False),
        Command("estop", ["estop", "--seconds", "4", "--connect", loopback_endpoint(z_robot)], listens=False),
        Command("task --serve-web", ["task", "obstacle", "--trials", "1", "--serve-web", "--web-port", str(task_web),
                                     "--grpc-port", str(task_grpc), "--listen", _moved(tool_default, z_task)],
                (z_task, task_web, task_grpc)),
        Command("console", ["console", "--seconds", "4", "--connect", loopback_endpoint(z_task)], listens=False),
        Command("router", ["router", "--seconds", "4", "--listen", _moved(tool_default, z_router)], (z_router,)),
        Command("demo --serve-web", ["demo", "--seconds", "3", "--out", str(tmp_path / "demo"), "--serve-web",
                                     "--web-port", str(demo_web), "--grpc-port", str(demo_grpc)],
                (demo_web, demo_grpc)),
        Command("bench transport", ["bench", "transport", "--seconds", "1", "--rate-hz", "100"]),
        Command("bench loop", ["bench", "loop", "--seconds", "2", "--endpoint", "standin"]),
        Command("bench naoqi", ["bench", "naoqi", "--seconds", "1"]),
        # A router (secured, on a free port) and its clients, each a process of its own.
        Command("bench fleet", ["bench", "fleet", "--robots", "1", "--seconds", "1", "--repeats", "1"]),
        # bench reader's one server, Rerun's catalog server, as the bench starts it (its other readers
        # read files and took most of its time here).
        Command("bench reader's catalog", ["-c", "import sys; from tools.bench.reader import ticks_catalog; "
                                           "sys.exit(ticks_catalog(sys.argv[1])[1] is not None)", str(rrd)],
                python=True),
        Command("bench soak", ["bench", "soak", "--minutes", "0.025", "--sample-s", "0.5", "--endpoint", "standin",
                               "--out", str(tmp_path / "soak")]),
        Command("bench faults", ["bench", "faults", "--scenario", "link-stall", "--stall-s", "0.5",
                                 "--out", str(tmp_path / "faults")]),
    ]
    for c in commands:
        c.start(tmp_path)
    task = next(c for c in commands if c.name.startswith("task"))
    watch([c for c in commands if c is not task], background=(sim, task, receiver), timeout_s=90)
    receiver.proc.stderr.close()
    commands = [record, sim, receiver, *commands]

    wide = {c.name: sorted(str(s) for s in c.seen if not s.on_loopback) for c in commands}
    assert not any(wide.values()), f"beyond loopback: { {k: v for k, v in wide.items() if v} }"
    for c in commands:
        ports = {s.port for s in c.seen}
        assert set(c.expect_ports) <= ports, f"{c.name} did not serve {sorted(set(c.expect_ports) - ports)}\n{c.report()}"
        if c.listens:
            assert c.seen, f"{c.name} served nothing while it ran\n{c.report()}"
        else:
            assert not c.seen and c.rc == 0, f"{c.name}, a client, listens or failed\n{c.report()}"
    by_name = {c.name: c for c in commands}
    # The daemon on a NAOqi robot started its guard, and the web viewer ran as its own process.
    assert any(" guard " in d for d in by_name["robot naoqi + guard"].descendants), by_name["robot naoqi + guard"].report()
    assert any("--serve-web" in d for d in by_name["robot --serve-web"].descendants)
    # On loopback, no line about other machines.
    assert "reachable from" not in by_name["robot --serve-web"].stderr


def test_bind_0_0_0_0_moves_the_web_viewer_and_says_so_in_one_line(tmp_path):
    z_robot, web, grpc, naoqi = (free_tcp_port() for _ in range(4))
    robot = Command("robot --serve-web --bind 0.0.0.0",
                    ["robot", "--endpoint", "standin", "--seconds", "4", "--serve-web", "--bind", "0.0.0.0",
                     "--web-port", str(web), "--grpc-port", str(grpc),
                     "--listen", _moved(load_config(None).zenoh.listen[0], z_robot)], (z_robot, web, grpc))
    sim = Command("sim naoqi --bind 0.0.0.0", ["sim", "naoqi", "--bind", "0.0.0.0", "--port", str(naoqi),
                                                "--seconds", "4"], (naoqi,))
    for c in (robot, sim):
        c.start(tmp_path)
    watch([robot, sim], timeout_s=60)
    for c in (robot, sim):  # (not their exit codes: a loaded machine's overruns end a daemon early)
        assert set(c.expect_ports) <= {s.port for s in c.seen}, c.report()
    moved = {s.port for s in robot.seen if not s.on_loopback}
    assert moved == {web, grpc}, robot.report()
    assert all(s.host == "0.0.0.0" for s in robot.seen if s.port in (web, grpc)), robot.report()
    lines = [ln for ln in robot.stderr.splitlines() if "reachable from" in ln]
    assert len(lines) == 1, robot.report()
    assert "no authentication" in lines[0] and "SSH tunnel" in lines[0] and f"port {web}" in lines[0]
    assert {s.port for s in sim.seen if s.host == "0.0.0.0"} == {naoqi}, sim.report()
    sim_lines = [ln for ln in sim.stderr.splitlines() if "reachable from" in ln]
    assert len(sim_lines) == 1 and "no authentication" in sim_lines[0], sim.report()
