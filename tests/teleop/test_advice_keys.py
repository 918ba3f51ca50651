"""Advice keys in the teleop window: a key press becomes an advice step, and the step on the
wire is the robot's advice operator of that name and argument."""

import pygame

from robot_side.walk.advice import ChangeArms, ScaleSwing, operator_from_command
from robot_side.link.wire import AdviceStep
from teleop.conditioning import Conditioned
from teleop.devices.protocol import DeviceReading
from teleop.live_view import WindowView
from teleop.publisher import AdviceSource, LinkState, PublisherStats


def test_window_view_turns_advice_keys_into_operators():
    names = ("C_roll_left", "C_pitch_left", "C_roll_right", "C_pitch_right")
    view = WindowView(names)
    try:
        assert isinstance(view, AdviceSource)
        for key in ("s", "x", "u"):  # x is no advice key
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=ord(key), unicode=key, mod=0, scancode=0))
        cond = Conditioned(t_mono_ns=0, values=(0.0,) * 4, raw=(0.0,) * 4, deadman=False, buttons=0, connected=True)
        view.update(DeviceReading(0, True), cond, LinkState(False, None, False, False), PublisherStats())
        steps = view.take_advice()
        assert steps == [AdviceStep("ScaleSwing", 0.9), AdviceStep("ChangeArms", 0.05)]
        # What the robot makes of them (the daemon decodes the same fields).
        assert [operator_from_command(*st.command_fields()) for st in steps] == [ScaleSwing(0.9), ChangeArms(0.05)]
        assert view.take_advice() == []
    finally:
        view.close()


def test_the_keyboard_devices_own_keys_are_never_also_advice():
    from teleop.devices.keyboard.keyboard import Keyboard
    from teleop.devices.protocol import UsesKeys
    from teleop.live_view import advice_legend

    keyboard = Keyboard()
    assert isinstance(keyboard, UsesKeys) and {"w", "s", "a", "d", "space"} <= keyboard.keys_in_use
    names = ("C_roll_left", "C_pitch_left", "C_roll_right", "C_pitch_right")
    view = WindowView(names, reserved_keys=keyboard.keys_in_use)
    try:
        for key in ("s", "w", "u", "n"):  # s and w steer the left hip: no ScaleSwing, no wider feet
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=ord(key), unicode=key, mod=0, scancode=0))
        cond = Conditioned(t_mono_ns=0, values=(0.0,) * 4, raw=(0.0,) * 4, deadman=False, buttons=0, connected=True)
        view.update(DeviceReading(0, True), cond, LinkState(False, None, False, False), PublisherStats())
        assert [st.operator for st in view.take_advice()] == ["ChangeArms", "ChangeFeetDistance"]
    finally:
        view.close()
    legend = advice_legend(keyboard.keys_in_use)
    assert not any(entry.startswith(("s:", "w:")) for entry in legend)
    assert legend[-1] == "(off: s, w steer the keyboard device)"
