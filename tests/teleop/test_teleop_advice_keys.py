"""Advice keys in the teleop window: a key press becomes an advice operator for the robot."""

import pygame

from robot_side.walk.advice import ChangeArms, ScaleSwing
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
        assert view.take_advice() == [ScaleSwing(0.9), ChangeArms(0.05)]
        assert view.take_advice() == []
    finally:
        view.close()
