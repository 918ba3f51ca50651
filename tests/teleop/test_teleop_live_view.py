import io

from robot_side.wire import CorrectionSpace
from teleop.conditioning import SIGNAL_NAMES, Conditioned
from teleop.devices.protocol import DeviceReading
from teleop.live_view import TerminalView, WindowView, status_line
from teleop.publisher import LinkState, PublisherStats

NAMES = SIGNAL_NAMES[CorrectionSpace.JOINT]


def sample(deadman: bool) -> tuple[DeviceReading, Conditioned]:
    r = DeviceReading(1, True, (0.5, 0.0, -0.25, 0.0), (deadman,))
    c = Conditioned(1, (0.05, 0.0, -0.025, 0.0), (0.5, 0.0, -0.25, 0.0), deadman, int(deadman), True)
    return r, c


def test_status_line_shows_deadman_link_raw_and_conditioned():
    r, c = sample(True)
    line = status_line(NAMES, c, LinkState(True, 0.012, False, False), PublisherStats(sent=7))
    assert line.startswith("[DEADMAN]") and "link up (12 ms)" in line
    assert "raw +0.50" in line and "C_roll_right=-0.025" in line and "sent 7" in line
    r, c = sample(False)
    assert "link down" in status_line(NAMES, c, LinkState(False, None, False, False), PublisherStats())
    assert "no-deadman" in status_line(NAMES, c, LinkState(False, None, False, False), PublisherStats())


def test_terminal_view_not_a_tty_writes_a_line_a_second():
    buf = io.StringIO()
    view = TerminalView(NAMES, stream=buf)
    r, c = sample(True)
    for _ in range(25):
        view.update(r, c, LinkState(True, 0.01, False, False), PublisherStats())
    view.close()
    assert buf.getvalue().count("\n") == 3


def test_window_view_headless_saves_screenshot(tmp_path):
    shot = tmp_path / "view.png"
    view = WindowView(NAMES, screenshot=str(shot), full_scale=(0.1,) * 4)
    r, c = sample(True)
    view.update(r, c, LinkState(True, 0.01, False, False), PublisherStats(sent=3))
    view.close()
    import pygame

    assert shot.exists()
    img = pygame.image.load(str(shot))
    assert img.get_size() == (640, 260)
    # The deadman box is drawn green when held.
    assert img.get_at((10, 10))[:3] == (40, 180, 60)
