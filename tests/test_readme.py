"""Every `mrmc ...` command of the README, as a reader would paste it.

Each code block's commands (fenced or indented) are taken in order, with the shell's own rules
(``\\`` continues a line, ``#`` starts a comment, ``&`` sends to the background):

- every command is parsed by the real ``mrmc`` parser: an option the README names and the
  command lacks fails here;
- each block then runs in a folder of its own, at a tiny size (``--seconds`` 1-3, free ports
  for the README's 7447 / 9559, a short demo recording wherever a block reads a session it
  did not record), its background commands alive until the block's last command has run;
- a command that needs what a test machine lacks is not run, and says why (``NEEDS``):
  a teacher at a gamepad, a Nao on the network, a display, lab machines; the experiments,
  minutes long even when small, run in their own test files at tiny sizes.
  A daemon whose teacher is such a person gets the scripted walk teacher instead, as the
  README itself offers (``--device walk_teacher``).

The blocks run several at a time; the whole test takes well under two minutes.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from tests.conftest import free_tcp_port

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
HARDWARE_DEVICES = {"gamepad", "wiimote", "keyboard"}
TEACHER_DEVICE = ("--device", "walk_teacher")
TAUGHT_S = "12"
# Files the README tells the reader to write by hand (their content is the README's own words).
# (7447 stands for the block's free port.)
HAND_WRITTEN = {
    "task.toml": '[correction]\nspace = "task"\n',
    "router.toml": '[zenoh]\nmode = "client"\nlisten = []\nconnect = ["tcp/127.0.0.1:7447"]\n',
}


@dataclass
class Command:
    line: int
    text: str
    argv: list[str]
    background: bool = False


@dataclass
class Block:
    line: int
    commands: list[Command] = field(default_factory=list)


def _mrmc_part(text: str) -> str | None:
    """The `mrmc ...` part of a shell line (after a prompt, or after `&&` in an install line)."""
    text = re.sub(r"^\S+\$ ", "", text.strip())
    text = re.sub(r"^chrt -f \d+ ", "", text)  # real-time priority for the command that follows
    for part in text.split("&&"):
        part = part.strip()
        if part.startswith(("mrmc ", ".venv/bin/mrmc ")) and not re.match(r"mrmc [a-z ]+: ", part):
            return part  # (`mrmc review: ...` is a line a command prints, shown in the README)
    return None


def readme_blocks(text: str) -> list[Block]:
    """The README's code blocks that hold `mrmc` commands, each command parsed as the shell would."""
    blocks: list[Block] = []
    lines = text.splitlines()
    fenced = False
    current: Block | None = None
    pending, pending_line = "", 0
    for number, raw in enumerate(lines, 1):
        if raw.strip().startswith("```"):
            fenced = not fenced
            current = None
            continue
        in_code = fenced or raw.startswith("    ")
        if not in_code:
            if raw.strip():
                current = None
            continue
        if current is None:
            current = Block(number)
            blocks.append(current)
        line = raw.strip()
        if pending:
            line, number = pending + " " + line, pending_line
        if line.endswith("\\"):
            pending, pending_line = line[:-1], number
            continue
        pending = ""
        part = _mrmc_part(line)
        if part is None:
            continue
        argv = shlex.split(part, comments=True)
        background = bool(argv) and argv[-1] == "&"
        current.commands.append(Command(number, part.split("#")[0].strip(), argv[1:-1] if background else argv[1:],
                                        background))
    return [b for b in blocks if b.commands]


def _opt(argv: list[str], name: str) -> str | None:
    return argv[argv.index(name) + 1] if name in argv and argv.index(name) + 1 < len(argv) else None


def needs(cmd: Command) -> str | None:
    """Why ``cmd`` is not run here (None: it is)."""
    a = cmd.argv
    if a[:1] == ["teleop"] and _opt(a, "--device") in HARDWARE_DEVICES:
        return f"a teacher at a {_opt(a, '--device')} (hardware)"
    endpoint = _opt(a, "--endpoint") or ""
    if endpoint == "ENDPOINT" and "--dry-run" not in a:
        return "a Nao (ENDPOINT stands for yours; the --dry-run line runs here on the simulated one)"
    if endpoint.startswith(("naoqi://", "naoqis://")) and not endpoint.split("//")[1].startswith("127.0.0.1"):
        return "a Nao on the network (hardware)"
    if endpoint in ("lola", "lola:///tmp/robocup"):
        return "a Nao V6's LoLA socket (hardware)"
    if (_opt(a, "--cluster") or "").startswith("tcp://"):
        return "a Dask scheduler on lab machines"
    if a[:1] == ["console"]:
        return "a display (the teacher console's window)"
    if a[:1] == ["experiment"]:
        from tools.cli import COMMANDS

        # Tests mirror the packages: tools/experiments/walk.py is run by tests/tools/experiments/test_walk.py.
        package, _, module = COMMANDS[("experiment", a[1])][0].rpartition(".")
        covered = REPO / "tests" / Path(*package.split(".")) / f"test_{module}.py"
        assert covered.exists(), f"README line {cmd.line}: no {covered.name} runs `mrmc experiment {a[1]}`"
        return f"minutes even when small: run at tiny sizes by {covered.relative_to(REPO).as_posix()}"
    return None


class Ports:
    """The README's ports (7447, 9559, ...) mapped to free ones, the same within a block."""

    def __init__(self) -> None:
        self.map: dict[str, int] = {}

    def sub(self, text: str) -> str:
        def repl(m: re.Match) -> str:
            port = self.map.setdefault(m.group(2), free_tcp_port())
            return f"{m.group(1)}127.0.0.1:{port}"
        text = re.sub(r"(tcp/|tls/|naoqi://)(?:[\w.-]+):(\d+)", lambda m: repl(m), text)
        return text

    def port(self, readme_port: str) -> int:
        return self.map.setdefault(readme_port, free_tcp_port())


def _config_text(a: list[str], folder: Path) -> str:
    config = _opt(a, "--config")
    return (folder / config).read_text() if config and (folder / config).exists() else ""


def tiny(cmd: Command, ports: Ports, folder: Path, *, daemon_for_later: bool) -> list[str]:
    """``cmd``'s arguments at a tiny size, on this block's free ports."""
    # Files the README puts in /tmp (sockets) go into the block's own folder: other runs share /tmp.
    a = [re.sub(r"/tmp/([\w.-]+)", lambda m: str(folder / m.group(1)), ports.sub(x)) for x in cmd.argv]
    if _opt(a, "--endpoint") == "ENDPOINT":
        a = _set(a, "--endpoint", "sim")
    if a[:2] == ["sim", "naoqi"]:
        a = [*a[:2], *_without(a[2:], "--port"), "--port", str(ports.port("9559"))]
    if a[:2] == ["keys", "init"]:
        a += ["--host", "127.0.0.1"]  # the block's link is on loopback
    if a[:1] == ["robot"] and a[1:2] != ["check"]:
        # A daemon a teacher teaches in the background walks long enough for corrections the
        # selection keeps (`mrmc fit` rightly refuses a session with none); one later commands
        # talk to, a few seconds; one on its own, one second.
        a = _set(a, "--seconds", TAUGHT_S if cmd.background else "6" if daemon_for_later else "1")
        if not any(o in a for o in ("--listen", "--zenoh-config")) and "[zenoh]" not in _config_text(a, folder):
            # Never the README's default port on a test machine: the block's own.
            a += ["--listen", f"tcp/127.0.0.1:{ports.port('7447')}"]
    if a[:1] in (["demo"], ["bench"]) and "--seconds" in a:
        a = _set(a, "--seconds", "1")
    if a[:1] == ["demo"]:
        a = _set(a, "--seconds", "2")
    if a[:2] == ["bench", "naoqi"]:
        a = _set(a, "--seconds", "1")
    if a[:1] == ["router"]:
        a = _set(a, "--seconds", "6")
    if a[:1] == ["task"]:
        a = _set(a, "--trials", "1")
        if not any(o in a for o in ("--listen", "--connect", "--zenoh-config")):
            a += ["--listen", f"tcp/127.0.0.1:{ports.port('7447')}"]
        if _opt(a, "--mode") == "train":
            a = _set(a, "--wait-s", "0.2")
    if a[:1] == ["stop"]:
        a = _set(a, "--wait-s", "5")
    if a[:1] == ["teleop"]:
        a = _set(a, "--seconds", "3")
        if not any(o in a for o in ("--connect", "--zenoh-config")):
            a += ["--connect", f"tcp/127.0.0.1:{ports.port('7447')}"]
    return a


def _without(a: list[str], name: str) -> list[str]:
    if name not in a:
        return a
    i = a.index(name)
    return a[:i] + a[i + 2:]


def _set(a: list[str], name: str, value: str) -> list[str]:
    return [*_without(a, name), name, value]


def _mrmc(args: list[str], cwd: Path, log: Path) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(PYTHONPATH=str(REPO), SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy")
    out = open(log, "w")  # noqa: SIM115 - closed with the process
    proc = subprocess.Popen([sys.executable, "-m", "tools.cli", *args], cwd=cwd, env=env, stdout=out,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    proc.log = log  # type: ignore[attr-defined]
    return proc


def _stop(proc: subprocess.Popen, timeout_s: float = 20.0, *, natural_s: float = 30.0) -> int:
    """Let ``proc`` end by its own --seconds (up to ``natural_s``), else Ctrl-C it, else kill it."""
    if "--seconds" in proc.args:
        try:
            proc.wait(natural_s)
        except subprocess.TimeoutExpired:
            pass
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode


def run_block(block: Block, folder: Path, sessions: dict[str, Path]) -> list[str]:
    """Run one block's commands in ``folder``; the failures, one line each (empty: all ran)."""
    folder.mkdir(parents=True)
    ports = Ports()
    for name, text in HAND_WRITTEN.items():
        (folder / name).write_text(text.replace("7447", str(ports.port("7447"))))
    failures: list[str] = []
    background: list[tuple[Command, subprocess.Popen]] = []
    runnable = [c for c in block.commands if needs(c) is None]
    for i, cmd in enumerate(block.commands):
        reason = needs(cmd)
        if reason is not None:
            # A person would teach the daemon started just before: the scripted walk teacher does.
            if (cmd.argv[:1] == ["teleop"] and background and background[-1][0].argv[:1] == ["robot"]
                    and background[-1][0].background):
                profile = "walk_teacher_task" if "task" in (_opt(cmd.argv, "--profile") or "") else "walk_teacher_joint"
                teacher = Command(cmd.line, cmd.text, ["teleop", *TEACHER_DEVICE, "--profile", profile,
                                                       "--view", "none"])
                args = _set(tiny(teacher, ports, folder, daemon_for_later=False), "--seconds", TAUGHT_S)
                proc = _mrmc(args, folder, folder / f"{cmd.line}.log")
                background.append((teacher, proc))
            continue
        # Sessions the block reads but does not record: a short demo's, or a task-space session's.
        for arg in cmd.argv:
            if arg.endswith(".rrd") and cmd.argv[:1] != ["robot"] and not (folder / arg).exists():
                (folder / arg).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy(sessions["task" if "task" in arg else "joint"], folder / arg)
        # A recording a daemon in the background writes is complete once it stops (README: kill -INT %1).
        for bg_cmd, bg in background:
            if bg_cmd.argv[:1] == ["robot"] and _opt(bg_cmd.argv, "--record") in cmd.argv:
                for other_cmd, other in background:
                    if other_cmd.argv[:1] == ["teleop"]:
                        _stop(other)
                _stop(bg)
        later = any(c is not cmd and block.commands.index(c) > i for c in runnable)
        daemon = cmd.argv[:1] in (["robot"], ["router"]) and "--seconds" not in cmd.argv and later
        args = tiny(cmd, ports, folder, daemon_for_later=daemon or cmd.background)
        proc = _mrmc(args, folder, folder / f"{cmd.line}.log")
        if cmd.background or daemon:
            background.append((cmd, proc))
            time.sleep(4.0 if cmd.argv[:1] in (["robot"], ["sim"], ["router"], ["task"]) else 0.5)
            continue
        try:
            rc = proc.wait(timeout=90)
        except subprocess.TimeoutExpired:
            rc = _stop(proc, natural_s=0)
        if rc != 0:
            failures.append(f"README line {cmd.line}: `{cmd.text}` -> exit {rc}: "
                            f"{proc.log.read_text()[-600:]}")  # type: ignore[attr-defined]
        # The robot a teacher taught: the teacher's turn ends with its daemon's.
        if cmd.argv[:1] == ["robot"]:
            for bg_cmd, bg in background:
                if bg_cmd.argv[:1] == ["teleop"]:
                    _stop(bg)
    for cmd, proc in reversed(background):
        rc = _stop(proc)
        # A background command ends by its --seconds or by our Ctrl-C (130 where it says so).
        if rc not in (0, 130):
            failures.append(f"README line {cmd.line}: `{cmd.text}` (in the background) -> exit {rc}: "
                            f"{proc.log.read_text()[-600:]}")  # type: ignore[attr-defined]
    return failures


def test_every_readme_command_parses_with_the_real_parser():
    from tools.cli import _build_parser

    commands = [c for b in readme_blocks(README.read_text()) for c in b.commands]
    assert len(commands) > 30, "the README's commands were not found"
    bad = []
    for cmd in commands:
        parser, chosen = _build_parser(cmd.argv)
        try:
            args, unknown = parser.parse_known_args(cmd.argv)
        except SystemExit:
            bad.append(f"line {cmd.line}: `{cmd.text}`: not accepted")
            continue
        if unknown or chosen is None:
            bad.append(f"line {cmd.line}: `{cmd.text}`: {unknown or 'no such command'}")
    assert not bad, "\n".join(bad)


def command_table(text: str) -> dict[tuple[str, ...], set[str]]:
    """The README's command table: command words -> the options its row names."""
    rows: dict[tuple[str, ...], set[str]] = {}
    for line in text.splitlines():
        m = re.match(r"\| `mrmc ([a-z ]+?)(?: [\[{A-Z-]|`)", line)
        if m:
            first_cell = re.split(r"(?<!\\)\|", line)[1]  # a `\|` inside a cell is not a column
            rows.setdefault(tuple(m.group(1).split()), set()).update(re.findall(r"--[a-z][a-z0-9-]*", first_cell))
    return rows


def test_the_command_table_names_every_option_the_readmes_examples_use():
    text = README.read_text()
    rows = command_table(text)
    # Options every experiment takes, named once in the table ("every mrmc experiment ... also takes").
    shared = {("experiment",): {"--workers", "--cluster"}}
    missing = []
    for cmd in (c for b in readme_blocks(text) for c in b.commands):
        words = tuple(w for w in cmd.argv if not w.startswith("-"))
        key = words[:2] if words[:2] in rows else words[:1]
        if key not in rows:
            missing.append(f"line {cmd.line}: `{cmd.text}`: no row for mrmc {' '.join(words[:2])}")
            continue
        used = {a.split("=")[0] for a in cmd.argv if a.startswith("--")}
        lacking = used - rows[key] - shared.get(key[:1], set())
        if lacking:
            missing.append(f"line {cmd.line}: `{cmd.text}`: the table's mrmc {' '.join(key)} lacks {sorted(lacking)}")
    assert not missing, "\n".join(missing)


def test_every_table_renders_as_one_table():
    # A blank line inside a table ends it: the rows after it render as raw pipes.
    lines = README.read_text().splitlines()
    broken = []
    for i, line in enumerate(lines):
        starts = line.startswith("|") and (i == 0 or not lines[i - 1].startswith("|"))
        if starts and not (i + 1 < len(lines) and re.match(r"^\|[\s:|-]+\|$", lines[i + 1])):
            broken.append(f"line {i + 1}: {line[:60]}")
    assert not broken, "rows without a table header (a blank line split their table?):\n" + "\n".join(broken)


def test_every_readme_command_runs_at_a_tiny_size_or_says_what_it_needs(tmp_path):
    from tools.ops.demo import run_demo

    # A task-space session taught by the scripted walk teacher (as the README's task block does),
    # recorded while the demo records a joint-space one.
    task = tmp_path / "task"
    task.mkdir()
    (task / "task.toml").write_text(HAND_WRITTEN["task.toml"])
    port = free_tcp_port()
    robot = _mrmc(["robot", "--endpoint", "sim", "--config", "task.toml", "--record", "task.rrd", "--seconds", TAUGHT_S,
                   "--listen", f"tcp/127.0.0.1:{port}"], task, task / "robot.log")
    teacher = _mrmc(["teleop", *TEACHER_DEVICE, "--profile", "walk_teacher_task", "--view", "none", "--seconds", TAUGHT_S,
                     "--connect", f"tcp/127.0.0.1:{port}"], task, task / "teacher.log")
    run_demo(seconds=2.0, out_dir=tmp_path / "demo")
    assert _stop(robot) == 0 and _stop(teacher) == 0, (task / "robot.log").read_text()[-600:]
    sessions = {"joint": tmp_path / "demo" / "demo.rrd", "task": task / "task.rrd"}
    blocks = readme_blocks(README.read_text())
    skipped = [(c.line, c.text, needs(c)) for b in blocks for c in b.commands if needs(c)]
    with ThreadPoolExecutor(max_workers=3) as pool:
        results = list(pool.map(lambda ib: run_block(ib[1], tmp_path / f"block{ib[0]}", sessions),
                                enumerate(blocks)))
    print(f"{sum(len(b.commands) for b in blocks)} commands in {len(blocks)} blocks; not run here:")
    for line, text, reason in skipped:
        print(f"  line {line}: {text}  -- needs {reason}")
    failures = [f for r in results for f in r]
    assert not failures, "\n\n".join(failures)


@pytest.mark.parametrize("text, argv, background", [
    ("mrmc robot --endpoint sim --record teach.rrd &          # the robot walks", ["robot", "--endpoint", "sim",
                                                                                  "--record", "teach.rrd"], True),
    ("python3 -m venv .venv && .venv/bin/pip install -e '.[test]' && .venv/bin/mrmc demo", ["demo"], False),
    ("mrmc review: cut.rrd: truncated recording (file truncated ...)\nmrmc review cut.rrd", ["review", "cut.rrd"], False),
    ("lab1$ mrmc experiment walk --runs 2 \\\n    --out x/   # two", ["experiment", "walk", "--runs", "2", "--out",
                                                                       "x/"], False),
])
def test_commands_are_taken_as_the_shell_takes_them(text, argv, background):
    block = readme_blocks("```\n" + text + "\n```\n")[0]
    assert [(c.argv, c.background) for c in block.commands] == [(argv, background)]
