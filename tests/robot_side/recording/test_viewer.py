"""Live viewing: the daemon's own recording reaches a real Rerun receiver (`rerun --port P --save F`)
through --spawn (an already running viewer on the port is reused), --rerun-url, the deprecated
--connect; no display means one warning line; --serve-web serves the web viewer."""

import threading
import time
import urllib.request

import pytest

from robot_side.config import load_config
from robot_side.link.transport import loopback_endpoint
from robot_side.recording.viewer import ViewerOptionError, ViewerOptions
from tests.conftest import free_tcp_port
from tools.bench.viewer import received_ticks, start_receiver, stop_receiver
from tools.cli import main


@pytest.fixture
def receiver(tmp_path):
    port = free_tcp_port()
    saved = tmp_path / "received.rrd"
    proc = start_receiver(port, saved)
    yield port, saved, proc
    stop_receiver(proc)


def _standin_cfg(tmp_path):
    cfg = tmp_path / "standin.toml"
    # Frames are counted: a loaded machine's overruns must not end the run early.
    cfg.write_text('[walk]\ncycle = "standing"\n[endpoint]\nurl = "standin"\n[safety]\nmax_overruns_in_row = 1000\n')
    return str(cfg)


def test_spawn_streams_the_daemons_own_recording_to_the_viewer_on_its_port(tmp_path, receiver, monkeypatch, capsys):
    # A display is claimed, and a viewer already listens on the port: rerun reuses it, so this
    # is the path a teacher's desktop takes, with the real receiver standing in for the window.
    port, saved, proc = receiver
    monkeypatch.setenv("DISPLAY", ":0")
    import dataclasses

    from robot_side.config import ZenohConfig
    from robot_side.daemon import run_daemon

    cfg = load_config(_standin_cfg(tmp_path))
    cfg = dataclasses.replace(cfg, zenoh=ZenohConfig(cfg.zenoh.prefix, cfg.zenoh.robot,
                                                     (loopback_endpoint(free_tcp_port()),), ()))
    summary = run_daemon(cfg, seconds=1.0, viewer=ViewerOptions(spawn=True, spawn_port=port))
    stop_receiver(proc)
    assert "disabled" not in capsys.readouterr().err
    assert summary.ticks == 50
    assert received_ticks(saved) == summary.ticks


@pytest.mark.parametrize("option", ["--rerun-url", "--connect"])
def test_rerun_url_and_the_deprecated_connect_reach_the_receiver(tmp_path, receiver, caplog, option):
    port, saved, proc = receiver
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    rc = main(["robot", "--config", _standin_cfg(tmp_path), "--seconds", "0.5", option, url,
               "--listen", loopback_endpoint(free_tcp_port())])
    stop_receiver(proc)
    assert rc == 0
    deprecated = [r.getMessage() for r in caplog.records if "deprecated" in r.getMessage()]
    if option == "--connect":
        assert len(deprecated) == 1 and "use --rerun-url" in deprecated[0]
    else:
        assert not deprecated
    assert received_ticks(saved) == 25


def test_spawn_without_a_display_is_one_warning_and_the_run_goes_on(tmp_path, monkeypatch, caplog):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rrd = tmp_path / "s.rrd"
    t0 = time.monotonic()
    rc = main(["robot", "--config", _standin_cfg(tmp_path), "--seconds", "1", "--spawn", "--record", str(rrd),
               "--listen", loopback_endpoint(free_tcp_port())])
    wall_s = time.monotonic() - t0
    assert rc == 0
    lines = [r.getMessage() for r in caplog.records if "--spawn" in r.getMessage()]
    assert len(lines) == 1 and "no display" in lines[0]
    assert received_ticks(rrd) == 50
    # Nothing waits for a viewer that is not there (the old path took ~14 s more for a 3 s run).
    assert wall_s < 8.0


def test_a_bad_viewer_url_is_a_one_line_error_exit_2(tmp_path, capsys):
    rc = main(["robot", "--config", _standin_cfg(tmp_path), "--seconds", "1", "--rerun-url", "tcp/127.0.0.1:9876"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and "rerun+http://HOST:9876/proxy" in err[0]
    with pytest.raises(ViewerOptionError):
        ViewerOptions(serve_web=True, web_port=0)


def test_serve_web_serves_the_web_viewer_and_the_recording_while_the_daemon_runs(tmp_path):
    import dataclasses
    import socket

    from robot_side.config import ZenohConfig
    from robot_side.daemon import run_daemon

    web_port, grpc_port = free_tcp_port(), free_tcp_port()
    cfg = load_config(_standin_cfg(tmp_path))
    cfg = dataclasses.replace(cfg, zenoh=ZenohConfig(cfg.zenoh.prefix, cfg.zenoh.robot,
                                                     (loopback_endpoint(free_tcp_port()),), ()))
    stop = threading.Event()
    result = {}
    worker = threading.Thread(target=lambda: result.setdefault("summary", run_daemon(
        cfg, stop_event=stop, viewer=ViewerOptions(serve_web=True, web_port=web_port, grpc_port=grpc_port))))
    worker.start()
    try:
        deadline = time.monotonic() + 20
        page = b""
        while time.monotonic() < deadline and not page:
            try:
                page = urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=2).read()
            except OSError:
                time.sleep(0.2)
        grpc_open = False
        while time.monotonic() < deadline and not grpc_open:
            # The gRPC server may come up a moment after the web page (seen under load).
            try:
                with socket.create_connection(("127.0.0.1", grpc_port), timeout=2):
                    grpc_open = True
            except OSError:
                time.sleep(0.2)
    finally:
        stop.set()
        worker.join(timeout=30)
    assert b"Rerun" in page
    assert grpc_open, f"nothing listens on the recording's gRPC port {grpc_port}"
    assert result["summary"].ticks > 0


@pytest.mark.parametrize("taken", ["--web-port", "--grpc-port"])
def test_a_taken_serve_web_port_is_one_line_exit_2(tmp_path, capsys, taken):
    import socket

    ports = {"--web-port": free_tcp_port(), "--grpc-port": free_tcp_port()}
    with socket.socket() as other:
        other.bind(("127.0.0.1", ports[taken]))
        other.listen()
        rc = main(["robot", "--config", _standin_cfg(tmp_path), "--seconds", "0.5", "--serve-web",
                   "--web-port", str(ports["--web-port"]), "--grpc-port", str(ports["--grpc-port"]),
                   "--listen", loopback_endpoint(free_tcp_port())])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert err == [f"mrmc robot: --serve-web: cannot listen on 127.0.0.1:{ports[taken]}: the address is already "
                   f"in use (choose another with {taken})"]


def test_the_web_viewer_process_ends_with_the_command_even_killed(tmp_path):
    # The web page is served by a `rerun` child; a daemon killed with SIGKILL must not leave it behind.
    import os
    import socket
    import subprocess
    import sys

    web_port, grpc_port = free_tcp_port(), free_tcp_port()
    proc = subprocess.Popen([sys.executable, "-m", "tools.cli", "robot", "--config", _standin_cfg(tmp_path),
                             "--serve-web", "--web-port", str(web_port), "--grpc-port", str(grpc_port),
                             "--listen", loopback_endpoint(free_tcp_port())],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=dict(os.environ))

    def serving() -> bool:
        with socket.socket() as s:
            return s.connect_ex(("127.0.0.1", web_port)) == 0

    try:
        deadline = time.monotonic() + 30
        while not serving() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
        assert serving(), "the web viewer never served"
    finally:
        proc.kill()
        proc.wait()
    deadline = time.monotonic() + 10
    while serving() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not serving(), f"the web viewer outlived its daemon on port {web_port}"
