"""The real Rerun viewer renders the recorded Nao: a screenshot of `mrmc review --viewer`'s layout
(the daemon's blueprint) with the 3D view not blank.

Needs a virtual X server and a software Vulkan driver (see .ci/run: apt packages xvfb and
mesa-vulkan-drivers); without them the test is skipped and says which is missing.
"""

import glob
import shutil
import subprocess

import numpy as np
import pytest

from tools.review import viewer_command, write_blueprint


def _missing() -> str | None:
    if shutil.which("xvfb-run") is None:
        return "xvfb-run not installed (apt package xvfb)"
    if not glob.glob("/usr/share/vulkan/icd.d/lvp_icd*.json"):
        return "no software Vulkan driver (apt package mesa-vulkan-drivers)"
    return None


@pytest.mark.skipif(_missing() is not None, reason=f"cannot render the viewer headless: {_missing()}")
def test_the_3d_view_shows_the_nao(tmp_path):
    from PIL import Image

    from tests.robot_side.test_body_log import _session

    rrd, _ = _session(tmp_path, "sim", seconds=1.0)
    rbl = write_blueprint(rrd, tmp_path / "layout.rbl")
    png = tmp_path / "shot.png"
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", *viewer_command(rrd, rbl),
           "--renderer", "vulkan", "--window-size", "1280x800", "--screenshot-to", str(png)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0 and png.exists(), done.stderr[-800:]
    image = np.asarray(Image.open(png).convert("RGB")).astype(int)
    h, w, _ = image.shape
    # The 3D view is the layout's left column (between the blueprint panel and the plots).
    view = image[int(0.06 * h):int(0.74 * h), int(0.17 * w):int(0.38 * w)]
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    orange = (r > 180) & (g > 80) & (g < 170) & (b < 90)     # the V5's orange tibias and ear discs
    light = (r > 170) & (g > 170) & (b > 170)                # its white shell
    assert orange.mean() > 3e-4 and light.mean() > 5e-3, (orange.mean(), light.mean())


def test_review_viewer_without_a_display_says_so_in_one_line(tmp_path, monkeypatch, caplog):
    from tests.robot_side.test_body_log import _session
    from tools import cli

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rrd, _ = _session(tmp_path, "standin", seconds=0.5)
    assert cli.main(["review", str(rrd), "--out", str(tmp_path / "plots"), "--viewer"]) == 0
    lines = [r.getMessage() for r in caplog.records if "--viewer" in r.getMessage()]
    assert len(lines) == 1 and "no display" in lines[0] and str(rrd) in lines[0]
