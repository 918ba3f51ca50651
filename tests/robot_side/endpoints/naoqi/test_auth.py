"""NAOqi 2.9: authenticated TLS sessions with real libqi, against the simulated Nao behind its 2.9 front door.

libqi's Python bindings cannot make a server require credentials (no authentication provider,
no TLS certificate for ``listenStandalone``), so the simulated NAOqi is fronted by
``sim_bridge.servers.auth_gate``: TLS, the user and token of libqi's own first message checked,
then the bytes passed through to the simulated NAOqi.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

from robot_side.endpoints.naoqi.auth import PASSWORD_ENV, TOKEN_ENV, USER_ENV, Credentials, resolve_credentials
from robot_side.endpoints.naoqi.endpoint import parse_naoqi_url
from tests.conftest import free_tcp_port

REPO = Path(__file__).resolve().parents[4]
needs_qi = pytest.mark.skipif(importlib.util.find_spec("qi") is None, reason="qi (mrmc[naoqi]) is not installed")


def test_credentials_come_from_the_environment_before_the_config():
    assert resolve_credentials(password="cfg", environ={}) == Credentials("nao", "cfg", "[endpoint.options] password")
    env = {USER_ENV: "teacher", PASSWORD_ENV: "envpw"}
    assert resolve_credentials(password="cfg", environ=env) == Credentials("teacher", "envpw", f"${PASSWORD_ENV}")
    assert resolve_credentials(environ={TOKEN_ENV: "tok"}).source == f"${TOKEN_ENV}"
    assert resolve_credentials(environ={}) is None
    with pytest.raises(ValueError, match="not both"):
        resolve_credentials(password="a", token="b", environ={})
    # The secret never shows in a repr (logs, summaries).
    assert "envpw" not in repr(resolve_credentials(environ=env))


def test_credentials_in_the_url_are_refused():
    assert parse_naoqi_url("naoqis://10.0.0.4") == ("10.0.0.4", 9503)
    assert parse_naoqi_url("naoqi://10.0.0.4") == ("10.0.0.4", 9559)
    with pytest.raises(ValueError, match="no credentials in the URL"):
        parse_naoqi_url("naoqis://nao:secret@10.0.0.4")


def _robot(url: str, env: dict[str, str], *extra: str) -> subprocess.CompletedProcess:
    clean = {k: v for k, v in os.environ.items() if not k.startswith("MRMC_NAOQI_")}
    return subprocess.run([sys.executable, "-m", "tools.cli", "robot", "--endpoint", url, "--seconds", "1",
                           "--listen", f"tcp/127.0.0.1:{free_tcp_port()}", *extra],
                          cwd=REPO, env={**clean, "PYTHONPATH": str(REPO), **env}, capture_output=True, text=True,
                          timeout=120)


@pytest.fixture
def naoqi_29():
    """The simulated Nao over NAOqi, and its 2.9 front door (TLS, user nao, password 'right horse')."""
    from sim_bridge.servers.auth_gate import AuthGate
    from sim_bridge.servers.naoqi import NaoqiSimServer

    with NaoqiSimServer(port=0) as server, AuthGate(backend_port=server.port, user="nao", token="right horse") as gate:
        yield server, gate


@needs_qi
def test_an_authenticated_session_passes_the_conformance_checker(naoqi_29, monkeypatch):
    from robot_side.endpoints.conformance import check_endpoint
    from robot_side.endpoints.table import create_endpoint

    server, gate = naoqi_29
    monkeypatch.setenv(PASSWORD_ENV, "right horse")
    check_endpoint(create_endpoint(f"naoqis://127.0.0.1:{gate.port}"))
    assert gate.accepted >= 2 and gate.refused == 0  # entered twice; every session authenticated
    assert server.state.calls.get("ALMotion.setAngles", 0) > 40


@needs_qi
def test_a_wrong_password_is_one_line_and_exit_2(naoqi_29):
    _, gate = naoqi_29
    proc = _robot(f"naoqis://127.0.0.1:{gate.port}", {PASSWORD_ENV: "wrong horse"})
    assert proc.returncode == 2, proc.stderr[-2000:]
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith(f"mrmc robot: NAOqi at tcps://127.0.0.1:{gate.port} ") and "wrong password or token" in last
    assert f"user 'nao' (${PASSWORD_ENV})" in last and "wrong horse" not in proc.stderr
    assert gate.refused == 1 and gate.accepted == 0


@needs_qi
def test_a_28_robot_asked_for_tls_is_one_line_and_exit_2(naoqi_29):
    server, _ = naoqi_29
    proc = _robot(f"naoqis://127.0.0.1:{server.port}", {PASSWORD_ENV: "right horse"})
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "does not speak TLS: a NAOqi 2.8 (or older) robot" in proc.stderr.strip().splitlines()[-1]


@needs_qi
def test_a_refused_handshake_is_one_line_and_exit_2(tmp_path):
    """A TLS server that demands a client certificate (libqi has none to give) refuses the handshake."""
    import socket
    import ssl
    import threading

    from sim_bridge.servers.auth_gate import self_signed_context

    ctx = self_signed_context(tmp_path)
    ctx.verify_mode = ssl.CERT_REQUIRED
    ctx.load_verify_locations(str(tmp_path / "robot.crt"))
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(1)

    def serve():
        conn, _ = listener.accept()
        try:
            ctx.wrap_socket(conn, server_side=True)
        except (ssl.SSLError, OSError):
            conn.close()

    threading.Thread(target=serve, daemon=True).start()
    proc = _robot(f"naoqis://127.0.0.1:{listener.getsockname()[1]}", {PASSWORD_ENV: "x"})
    listener.close()
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "handshake failure" in proc.stderr.strip().splitlines()[-1]


@needs_qi
def test_credentials_are_never_sent_without_tls_nor_tls_without_credentials():
    proc = _robot("naoqi://127.0.0.1:9", {PASSWORD_ENV: "pw"})
    assert proc.returncode == 2 and "only sent over TLS" in proc.stderr.strip().splitlines()[-1]
    proc = _robot("naoqis://127.0.0.1:9", {})
    assert proc.returncode == 2 and f"set ${PASSWORD_ENV}" in proc.stderr.strip().splitlines()[-1]


def test_the_guard_gets_the_configs_credentials_through_its_environment_not_its_command_line(monkeypatch):
    import dataclasses

    from robot_side.config import EndpointConfig, load_config
    from robot_side.safety.guard import guard_command, guard_environment

    monkeypatch.delenv(PASSWORD_ENV, raising=False)
    monkeypatch.delenv(TOKEN_ENV, raising=False)
    config = dataclasses.replace(load_config(), endpoint=EndpointConfig(
        url="naoqis://10.0.0.4", options=(("password", "from config"), ("user", "teacher"))))
    env = guard_environment(config)
    assert env[TOKEN_ENV] == "from config" and env[USER_ENV] == "teacher"
    assert not any("from config" in arg for arg in guard_command(config))
