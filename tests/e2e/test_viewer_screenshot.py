"""The real Rerun viewer renders the recorded Nao: a screenshot of `mrmc review --viewer`'s layout
(the daemon's blueprint) with the 3D view not blank.

Needs a virtual X server and a software Vulkan driver (see .ci/run: apt packages xvfb and
mesa-vulkan-drivers); without them the test is skipped and says which is missing.
"""

import glob
import re
import shutil
import subprocess

import numpy as np
import pytest

from tools.review.summary import viewer_command, write_blueprint


def _missing() -> str | None:
    if shutil.which("xvfb-run") is None:
        return "xvfb-run not installed (apt package xvfb)"
    if not glob.glob("/usr/share/vulkan/icd.d/lvp_icd*.json"):
        return "no software Vulkan driver (apt package mesa-vulkan-drivers)"
    return None


# Lines the viewer prints about this machine (a container, a software renderer, Xvfb), not the recording.
_ENVIRONMENT_WARNINGS = ("Docker container", "XSETTINGS", "XRandR", "Software rasterizer", "locale")


def _screenshot(rrd, tmp_path):
    """The viewer's first picture of ``rrd`` with the daemon's layout, as an RGB array, and its warnings."""
    from PIL import Image

    from tests.conftest import free_tcp_port

    rbl = write_blueprint(rrd, tmp_path / "layout.rbl")
    png = tmp_path / "shot.png"
    # Its own gRPC port: the viewer listens on one, and the default may be another viewer's.
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", *viewer_command(rrd, rbl), "--port", str(free_tcp_port()),
           "--renderer", "vulkan", "--window-size", "1280x800", "--screenshot-to", str(png)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0 and png.exists(), done.stderr[-800:]
    plain = re.sub(r"\x1b\[[0-9;]*m", "", done.stderr)
    warnings = [line for line in plain.splitlines() if re.search(r"\b(WARN|ERROR)\b", line)
                and not any(w in line for w in _ENVIRONMENT_WARNINGS)]
    return np.asarray(Image.open(png).convert("RGB")).astype(int), warnings


def _body_view(image):
    # The 3D view is the layout's left column (the side panels start collapsed), under the top bar.
    h, w, _ = image.shape
    return image[int(0.06 * h):int(0.95 * h), int(0.02 * w):int(0.43 * w)]


@pytest.mark.skipif(_missing() is not None, reason=f"cannot render the viewer headless: {_missing()}")
def test_the_3d_view_shows_the_nao_at_the_latest_tick(tmp_path):
    from tests.robot_side.recording.test_body_log import _session

    rrd, _ = _session(tmp_path, "sim", seconds=1.0)
    image, warnings = _screenshot(rrd, tmp_path)
    assert warnings == []
    view = _body_view(image)
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    orange = (r > 180) & (g > 80) & (g < 170) & (b < 90)     # the V5's orange tibias and ear discs
    light = (r > 170) & (g > 170) & (b > 170)                # its white shell
    assert orange.mean() > 3e-4 and light.mean() > 5e-3, (orange.mean(), light.mean())


@pytest.mark.skipif(_missing() is not None, reason=f"cannot render the viewer headless: {_missing()}")
def test_the_correction_arrows_are_drawn_and_the_viewer_does_not_warn(tmp_path):
    # A recording whose every tick applies a 0.02 rad correction on each hip: 20 cm arrows.
    from robot_side.recording.body_log import CORRECTION_ARROW_COLOUR
    from robot_side.config import LogConfig
    from robot_side.recording.logger import TickLogger
    from tests.robot_side.recording.test_body_log import _crouch, _frame

    rrd = tmp_path / "arrows.rrd"
    q = _crouch()
    with TickLogger(LogConfig(), record_path=rrd) as logger:
        for k in range(25):
            logger.log_frame(_frame(q, np.array([0.02, -0.02, -0.02, -0.02]), tick=k))
    image, warnings = _screenshot(rrd, tmp_path)
    # Before the arrows had the viewer's own Arrow types it warned ('Arrows3D:vectors ... none of the
    # expected physical arrow types') and drew nothing.
    assert warnings == []
    view = _body_view(image)
    magenta = np.all(np.abs(view - np.array(CORRECTION_ARROW_COLOUR)) < 60, axis=-1)
    assert magenta.mean() > 5e-4, magenta.mean()


@pytest.mark.skipif(_missing() is not None, reason=f"cannot render the viewer headless: {_missing()}")
def test_a_truncated_recording_repaired_by_log_repair_opens_in_the_viewer(tmp_path):
    # The viewer loads nothing from a file cut inside a message ("Data source finished without
    # loading a recording"); `mrmc log repair`'s copy shows the Nao.
    from tests.robot_side.recording.test_body_log import _session
    from tools.logs.reader import mid_message_cut
    from tools.logs.repair import repair

    rrd, _ = _session(tmp_path, "sim", seconds=2.0)
    data = rrd.read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(data[:mid_message_cut(data, int(0.85 * len(data)))])
    result = repair(cut, tmp_path / "repaired.rrd")
    assert result["truncated"] and result["repaired_by"] == "rerun rrd merge" and result["ticks_kept"] > 0
    image, warnings = _screenshot(tmp_path / "repaired.rrd", tmp_path)
    assert warnings == []
    view = _body_view(image)
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    light = (r > 170) & (g > 170) & (b > 170)                # the Nao's white shell
    assert light.mean() > 5e-3, light.mean()


def test_review_viewer_without_a_display_says_so_in_one_line(tmp_path, monkeypatch, caplog):
    from tests.robot_side.recording.test_body_log import _session
    from tools import cli

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rrd, _ = _session(tmp_path, "standin", seconds=0.5)
    assert cli.main(["review", str(rrd), "--out", str(tmp_path / "plots"), "--viewer"]) == 0
    lines = [r.getMessage() for r in caplog.records if "--viewer" in r.getMessage()]
    assert len(lines) == 1 and "no display" in lines[0] and str(rrd) in lines[0]
