"""Suite-wide settings and fixtures: headless pygame, free ports, real Zenoh sessions on loopback,
a daemon config, the simulated Nao's NAOqi server with a daemon on it."""

import dataclasses
import os
import signal
import socket

# The suite runs with what every mrmc command runs with, one BLAS thread per process, set before
# numpy loads here and inherited by every process a test starts (tools.cli.one_blas_thread: idle
# OpenBLAS threads spin on the cores the simulations and the other processes need).
from tools.cli import one_blas_thread

one_blas_thread()

import pytest  # noqa: E402
import zenoh  # noqa: E402

from robot_side.config import EndpointConfig, WalkConfig, ZenohConfig, load_config  # noqa: E402
from robot_side.link.transport import loopback_endpoint, make_config  # noqa: E402

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

# A suite started in the background by a non-interactive shell (`pytest &`, nohup) inherits SIGINT
# ignored, and so would every mrmc process it starts: the Ctrl-C tests would then see a Ctrl-C
# ignored. They test a terminal's Ctrl-C, so the processes they start get SIGINT as a terminal's do.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def tcp_port() -> int:
    return free_tcp_port()


@pytest.fixture
def wait_for_robot_states():
    """``wait(proc, endpoint, n, timeout_s=20) -> int``: connect to a daemon subprocess's Zenoh
    endpoint as teleop does and count its state broadcasts until ``n`` arrived, the process
    exited or the timeout passed; returns the count (the daemon is ticking when it is >= n)."""
    import time

    import zenoh

    from robot_side.link.transport import Keys, make_config

    def wait(proc, endpoint: str, n: int, timeout_s: float = 20.0) -> int:
        states = []
        with zenoh.open(make_config(connect=[endpoint])) as session:
            sub = session.declare_subscriber(Keys().state, lambda s: states.append(s))
            deadline = time.monotonic() + timeout_s
            while len(states) < n and time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.02)
            sub.undeclare()
        return len(states)

    return wait


@pytest.fixture
def lola_socket_path():
    """A fresh Unix socket path for a simulated LoLA (short: a socket path has at most 107 bytes)."""
    import shutil
    import tempfile
    from pathlib import Path

    folder = Path(tempfile.mkdtemp(prefix="mrmc-lola-"))
    yield folder / "robocup"
    shutil.rmtree(folder, ignore_errors=True)



@pytest.fixture
def robot_session(tcp_port):
    """A session listening on 127.0.0.1:<free port>, as the daemon's would."""
    with zenoh.open(make_config(listen=[loopback_endpoint(tcp_port)])) as session:
        yield session


@pytest.fixture
def connect_teacher(tcp_port):
    """Open teacher-side sessions that connect to the free port; all closed at teardown."""
    sessions = []

    def _open():
        s = zenoh.open(make_config(connect=[loopback_endpoint(tcp_port)]))
        sessions.append(s)
        return s

    yield _open
    for s in sessions:
        s.close()


@pytest.fixture
def daemon_config(tcp_port):
    """The default config on a free port with the synthetic standing cycle and the stand-in."""
    config = load_config()
    return dataclasses.replace(
        config,
        zenoh=ZenohConfig(config.zenoh.prefix, "testbot", (loopback_endpoint(tcp_port),), ()),
        walk=WalkConfig(cycle="standing"),
        endpoint=EndpointConfig(url="standin"),
    )


@pytest.fixture
def naoqi_daemon(wait_for_robot_states, tmp_path):
    """``start(n_states, hand_guard=False) -> (daemon, truth)``: `mrmc sim naoqi` and `mrmc robot
    --endpoint naoqi://` as real processes, the daemon ticking (``n_states`` state broadcasts seen),
    and the simulated Nao's ``MrmcSimTruth`` service; with ``hand_guard`` the daemon's own guard is
    off (``[guard] enabled = false``) and a `mrmc guard` is run by hand beside it, as the README
    suggests. At teardown the session closes, a stopped daemon is resumed and killed, the guard
    and the server stop."""
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    from sim_bridge.servers.naoqi import connect_session, start_server_process, stop_server_process

    repo = Path(__file__).resolve().parents[1]
    started: list = []

    env = dict(os.environ, PYTHONPATH=str(repo))

    def start(n_states: int, *, hand_guard: bool = False):
        from robot_side.safety.guard import READY_LINE

        port, zport = free_tcp_port(), free_tcp_port()
        server = start_server_process(port)
        extra = []
        if hand_guard:
            config = tmp_path / f"no-guard-{zport}.toml"
            config.write_text("[guard]\nenabled = false\n")
            extra = ["--config", str(config)]
        daemon = subprocess.Popen(
            [sys.executable, "-m", "tools.cli", "robot", "--endpoint", f"naoqi://127.0.0.1:{port}",
             "--listen", f"tcp/127.0.0.1:{zport}", "--seconds", "60", "--json", *extra],
            cwd=repo, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        started.append([server, daemon, None, None])
        if hand_guard:
            guard = started[-1][3] = subprocess.Popen(
                [sys.executable, "-m", "tools.cli", "guard", "--endpoint", f"naoqi://127.0.0.1:{port}",
                 "--connect", f"tcp/127.0.0.1:{zport}"],
                cwd=repo, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
            assert guard.stdout.readline().strip() == READY_LINE
        seen = wait_for_robot_states(daemon, f"tcp/127.0.0.1:{zport}", n_states, timeout_s=40)
        assert seen >= n_states, "the daemon never ticked"
        session = started[-1][2] = connect_session(f"tcp://127.0.0.1:{port}", services=("MrmcSimTruth",))
        return daemon, session.service("MrmcSimTruth")

    yield start
    for server, daemon, session, guard in started:
        if session is not None:
            session.close()
        if daemon.poll() is None:
            os.kill(daemon.pid, signal.SIGCONT)
            daemon.kill()
        daemon.communicate()
        if guard is not None:
            if guard.poll() is None:
                guard.terminate()
            guard.communicate(timeout=10)
        stop_server_process(server)
