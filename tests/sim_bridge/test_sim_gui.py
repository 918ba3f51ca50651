"""PyBullet's GUI as a sim endpoint option ([endpoint.options] gui = true): one clear line and
exit 3 without a display; a real window under a virtual X server otherwise."""

import os
import shutil
import subprocess
import sys

import pytest

from robot_side.link.transport import loopback_endpoint
from tests.conftest import free_tcp_port
from tools.cli import main


def _gui_config(tmp_path):
    cfg = tmp_path / "gui.toml"
    # Software OpenGL under Xvfb draws slowly: overruns must not end the run this checks opens the window.
    cfg.write_text('[endpoint]\nurl = "sim"\n[endpoint.options]\ngui = true\n[safety]\nmax_overruns_in_row = 1000\n')
    return str(cfg)


def test_gui_without_a_display_is_one_line_and_exit_3(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rc = main(["robot", "--config", _gui_config(tmp_path), "--seconds", "1",
               "--listen", loopback_endpoint(free_tcp_port())])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 3
    assert len(err) == 1 and "needs a display" in err[0] and "gui" in err[0]


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="xvfb-run not installed (apt package xvfb)")
def test_gui_opens_pybullets_window_under_a_virtual_display(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run(
        ["xvfb-run", "-a", sys.executable, "-m", "tools.cli", "robot", "--config", _gui_config(tmp_path),
         "--seconds", "1", "--listen", loopback_endpoint(free_tcp_port()), "--json"],
        capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 0, done.stderr[-600:]
    assert '"ticks": 50' in done.stdout
