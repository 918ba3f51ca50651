import time

import pytest

from robot_side.link.wire import RobotState
from teleop.devices import (
    DEVICES,
    FAKE_DEVICES,
    DeviceError,
    check_device,
    create_device,
    device_class,
)
from teleop.devices.gamepad.configuration_gamepad import GamepadConfig
from teleop.devices.gamepad.gamepad import Gamepad
from teleop.devices.gamepad.virtual import VirtualGamepad
from teleop.devices.keyboard.keyboard import Keyboard
from teleop.devices.scripted.configuration_scripted import ScriptedConfig
from teleop.devices.scripted.scripted import ScriptedTeacher
from teleop.profiles import load_profile


def test_device_table_is_lazy_strings_and_resolves():
    for name, spec in {**DEVICES, **FAKE_DEVICES}.items():
        assert isinstance(spec, str) and ":" in spec
        cls = device_class(name)
        assert cls.name == name
    with pytest.raises(DeviceError, match="allowed"):
        device_class("theremin")


@pytest.mark.parametrize("name", sorted(set(DEVICES) - {"wiimote"}) + sorted(FAKE_DEVICES))
def test_every_openable_device_conforms(name):
    with VirtualGamepad():  # so the gamepad finds a controller
        readings = check_device(create_device(name))
    assert readings
    if name == "gamepad":
        assert readings[-1].connected and len(readings[-1].axes) == 6


def test_gamepad_reads_virtual_controller_and_survives_unplug_replug():
    profile = load_profile("gamepad_joint")  # deadman = button 5, right stick = axes 3/4
    cond = profile.conditioner()
    with VirtualGamepad(n_axes=6, n_buttons=15, n_hats=1) as vg, Gamepad() as gp:
        vg.set_axis(0, 0.5)
        vg.set_axis(4, -1.0)
        vg.set_button(5, True)
        vg.set_hat(0, (-1, 1))
        r = gp.poll()
        assert r.connected and r.axes[0] == pytest.approx(0.5, abs=1e-3)
        assert r.buttons[5] and not r.buttons[0]
        assert r.hats == ((-1, 1),)
        c = cond(r)
        assert c.deadman
        assert c.values[0] == pytest.approx(0.1 * (0.5 - 0.08), abs=1e-3)
        assert c.values[3] == pytest.approx(0.1 * (1.0 - 0.08), abs=1e-3)  # inverted Y

        vg.unplug()  # pulled out with the deadman held
        r = gp.poll()
        assert not r.connected and r.buttons == () and r.axes == ()
        c = cond(r)
        assert not c.deadman and c.values == (0.0, 0.0, 0.0, 0.0)
        assert not gp.poll().connected  # stays gone

        vg.plug()
        vg.set_axis(3, 0.75)
        vg.set_button(5, True)
        r = gp.poll()
        assert r.connected and r.axes[3] == pytest.approx(0.75, abs=1e-3) and r.buttons[5]
        assert cond(r).deadman
        assert gp.plug_events == 2


def test_gamepad_without_controller_gives_up_after_its_plug_wait_like_the_wiimote():
    # Before, it waited forever; the Wiimote exits at once. Both now end in a DeviceError (teleop: exit 1).
    t0 = time.monotonic()
    with pytest.raises(DeviceError, match="no joystick found .* within 0.3 s: plug one in, or try without a pad"):
        with Gamepad(GamepadConfig(plug_wait_s=0.3)):
            pass
    assert 0.3 <= time.monotonic() - t0 < 3.0


def test_keyboard_posted_events():
    import pygame

    with Keyboard() as kb:
        def key(kind, k):
            pygame.event.post(pygame.event.Event(kind, key=k, mod=0, unicode="", scancode=0))

        key(pygame.KEYDOWN, pygame.K_SPACE)
        key(pygame.KEYDOWN, pygame.K_RIGHT)
        key(pygame.KEYDOWN, pygame.K_s)
        r = kb.poll()
        assert r.buttons[0] and r.axes == (1.0, 0.0, 0.0, -1.0)
        key(pygame.KEYDOWN, pygame.K_LEFT)  # both of a pair: 0
        assert kb.poll().axes[0] == 0.0
        key(pygame.KEYUP, pygame.K_RIGHT)
        key(pygame.KEYUP, pygame.K_SPACE)
        r = kb.poll()
        assert r.axes[0] == -1.0 and not r.buttons[0]
        cond = load_profile("keyboard_joint").conditioner()
        assert not cond(r).deadman
        pygame.event.post(pygame.event.Event(pygame.WINDOWFOCUSLOST))
        assert kb.poll().axes == (0.0, 0.0, 0.0, 0.0)


def test_scripted_time_windows_hold_the_deadman():
    t = ScriptedTeacher(ScriptedConfig(script="sine", start_delay_s=1.0, window_on_s=2.0, window_off_s=1.0))
    axes, dm = t.command(0.5, 0)
    assert not dm and axes == (0.0,) * 4
    axes, dm = t.command(1.5, 0)
    assert dm and any(a != 0 for a in axes)
    assert not t.command(3.5, 0)[1]
    assert t.command(4.2, 0)[1]
    step = ScriptedTeacher(ScriptedConfig(script="step", amplitude=0.4))
    assert step.command(1.5, 0) == ((0.4, 0.0, 0.4, 0.0), True)
    assert step.command(4.5, 0) == ((-0.4, 0.0, -0.4, 0.0), True)
    assert ScriptedTeacher(script="idle").command(1.5, 0) == ((0.0,) * 4, False)


def test_scripted_over_20_s_corrects_part_of_the_time_without_robot_state():
    t = ScriptedTeacher()  # balance, no state arrives -> time-based fallback
    samples = [t.command(k * 0.01, k * 10_000_000) for k in range(2000)]
    held = [a for a, dm in samples if dm]
    assert 0.3 * len(samples) < len(held) < 0.9 * len(samples)
    assert sum(1 for a in held if any(abs(x) > 0.01 for x in a)) > 0.5 * len(held)
    assert all(a == (0.0,) * 4 for a, dm in samples if not dm)
    assert t.fallback_ticks == 2000 and t.used_state_ticks == 0


def state(angle_x: float, angle_y: float, fallen: bool = False) -> RobotState:
    return RobotState(0, 0, 0, 0, 0, 0, False, fallen, sensors=(0.0, 0.0, -9.8, 0.0, 0.0, angle_x, angle_y))


def test_scripted_balance_reacts_to_robot_state_after_its_delay():
    cfg = ScriptedConfig(gain=2.0, reaction_delay_s=0.15, start_delay_s=0.0, window_on_s=10.0)
    t = ScriptedTeacher(cfg)
    ms = 1_000_000
    t.observe_state(state(0.0, 0.0), 0)
    t.observe_state(state(0.1, -0.05), 100 * ms)
    # At 200 ms only the state of t=0 is 150 ms old: no lean yet.
    assert t.command(0.2, 200 * ms)[0] == (0.0, 0.0, 0.0, 0.0)
    axes, dm = t.command(0.3, 300 * ms)
    assert dm and axes == pytest.approx((-0.2, 0.1, -0.2, 0.1))  # opposes the lean
    # A big lean makes it intervene outside its windows too; a fall releases the deadman.
    t2 = ScriptedTeacher(ScriptedConfig(start_delay_s=100.0, reaction_delay_s=0.0))
    t2.observe_state(state(0.3, 0.0), 0)
    assert t2.command(0.01, 1 * ms)[1]
    t2.observe_state(state(0.3, 0.0, fallen=True), 2 * ms)
    assert t2.command(0.01, 3 * ms) == ((0.0,) * 4, False)
    # State older than the timeout counts as absent -> fallback.
    assert t2.command(5.0, 5000 * ms)[1] is False and t2.fallback_ticks == 1
    # A state without the torso angles is ignored.
    t2.observe_state(RobotState(0, 0, 0, 0, 0, 0, False, False, sensors=(1.0,)), 0)
    assert t2.states_seen == 2


def test_scripted_balance_schedule_starts_at_the_first_robot_state():
    # The teacher process may be up long before the robot's first tick (a slow daemon start):
    # its start delay still lets the robot walk for start_delay_s before the first window.
    t = ScriptedTeacher(ScriptedConfig(start_delay_s=1.0, window_on_s=2.0, window_off_s=1.0,
                                       reaction_delay_s=0.0))
    ms = 1_000_000
    assert t.in_window(4.6)  # by the teacher's own clock this is inside a window
    held = {}
    for k in range(250):  # the robot's states every 20 ms from teacher time 4.5 s, a small sway
        now = (4500 + 20 * k) * ms
        t.observe_state(state(0.05, 0.0), now)
        held[k * 20] = t.command(now * 1e-9, now)
    assert held[100] == ((0.0,) * 4, False)  # 0.1 s after the robot appeared
    axes, dm = held[1100]  # 1.1 s after: the first window
    assert dm and axes[0] == pytest.approx(-0.1)
    assert held[3100][1] is False  # 3.1 s after: between windows
    assert held[4100][1] is True  # 4.1 s after: the second window


def test_scripted_config_validation():
    with pytest.raises(ValueError, match="allowed"):
        ScriptedConfig(script="dance")
    with pytest.raises(ValueError, match="amplitude"):
        ScriptedConfig(amplitude=2.0)


class _OutOfRangeAxes:
    """A broken device: the conformance checker must reject it."""

    name = "broken"

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        pass

    def poll(self):
        from teleop.devices.protocol import DeviceReading

        return DeviceReading(0, False, (1.5,), (True,))


def test_check_device_rejects_a_broken_device():
    with pytest.raises(AssertionError, match="axes"):
        check_device(_OutOfRangeAxes())
