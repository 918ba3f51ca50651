import io

import pytest

from robot_side.link.wire import CorrectionSpace, RobotState
from teleop.conditioning import SIGNAL_NAMES, Conditioned
from teleop.devices.protocol import DeviceReading
from teleop.live_view import (
    STATE_SENSORS,
    PhaseBand,
    TerminalView,
    WindowView,
    advice_legend,
    status_line,
)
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
    assert img.get_size() == (820, 640)
    # The deadman box is drawn green when held.
    assert img.get_at((10, 10))[:3] == (40, 180, 60)


def _state(k, *, sensors, intervening=False, action=(0.0,) * 4):
    return RobotState(k, 0, k, k % 52, 0, 0, intervening, False, tuple(sensors), tuple(action))


def test_phase_band_is_the_unteached_states_mean_and_sigma_per_phase_bin():
    band = PhaseBand(2, phase_bin=4, min_samples=3)
    assert band.band(0, 0) is None
    for k, x in enumerate((1.0, 2.0, 3.0)):  # phases 0, 1, 2: one bin
        band.update(_state(k, sensors=(x, -x)))
    band.update(_state(2, sensors=(50.0, 50.0)))  # the same broadcast seen again (sequence 2) counts once
    band.update(_state(3, sensors=(100.0, 100.0), intervening=True))  # a corrected state is not the band
    lo, hi = band.band(1, 0)
    assert (lo + hi) / 2 == pytest.approx(2.0) and (hi - lo) / 2 == pytest.approx(3.0 * 1.0)
    assert band.band(1, 1)[1] == pytest.approx(-2.0 + 3.0)
    assert band.band(4, 0) is None and band.phases_with_band == 1


def test_window_view_shows_the_robot_state_and_its_whole_advice_legend(tmp_path):
    shot = tmp_path / "state.png"
    view = WindowView(NAMES, screenshot=str(shot), full_scale=(0.1,) * 4, size=(420, 620))
    r, c = sample(True)
    view.update(r, c, LinkState(False, None, False, False), PublisherStats())  # no state yet: says so
    for k in range(200):
        view.band.update(_state(k, sensors=(0.1 * (k % 3),) * len(STATE_SENSORS)))
    state = _state(200, sensors=(5.0,) + (0.1,) * (len(STATE_SENSORS) - 1), intervening=True,
                   action=(0.05, 0.0, -0.05, 0.0))
    view.update(r, c, LinkState(True, 0.01, True, False, state=state), PublisherStats(sent=9))
    lines = view.legend_lines()
    assert len(lines) > 1 and all(view.legend_width(line) <= 420 - 16 for line in lines)
    for entry in advice_legend():  # every advice key is shown, none cut off
        assert any(entry in line for line in lines)
    view.close()
    assert shot.exists()
