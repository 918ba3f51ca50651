"""Keyboard device: key state tracked from KEYDOWN/KEYUP events.

``pygame.key.get_pressed()`` reflects only what SDL's keyboard driver saw, not events posted
with ``pygame.event.post`` (measured with the dummy driver), so the state is kept from the
events themselves; losing window focus releases every key, the deadman included.
"""

from __future__ import annotations

import time

from teleop.devices import pygame_host
from teleop.devices.keyboard.configuration_keyboard import KeyboardConfig
from teleop.devices.protocol import DeviceError, DeviceReading


class Keyboard:
    """Arrow keys / WASD as axes, space as the deadman button."""

    name = "keyboard"

    def __init__(self, config: KeyboardConfig | None = None) -> None:
        self.config = config or KeyboardConfig()
        self._pygame = None
        self._inbox = None
        self._down: set[int] = set()
        self._axis_keys: list[tuple[int, int]] = []
        self._button_keys: list[int] = []

    @property
    def keys_in_use(self) -> frozenset[str]:
        """Every key this device reads (its axes and buttons), by pygame key name."""
        return frozenset({key for pair in self.config.axes for key in pair} | set(self.config.buttons))

    def __enter__(self) -> Keyboard:
        pg = pygame_host.acquire()
        self._pygame = pg
        try:
            def code(name: str) -> int:
                try:
                    return pg.key.key_code(name)
                except ValueError:
                    raise DeviceError(f"keyboard: unknown key name {name!r}") from None

            self._axis_keys = [(code(p), code(m)) for p, m in self.config.axes]
            self._button_keys = [code(b) for b in self.config.buttons]
            if pg.display.get_surface() is None:
                pg.display.set_mode(self.config.window_size)
                pg.display.set_caption("mrmc teleop: hold SPACE to correct")
            self._inbox = pygame_host.subscribe(
                (pg.KEYDOWN, pg.KEYUP, pg.WINDOWFOCUSLOST, pg.WINDOWHIDDEN))
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        if self._inbox is not None:
            pygame_host.unsubscribe(self._inbox)
            self._inbox = None
        self._down.clear()
        if self._pygame is not None:
            self._pygame = None
            pygame_host.release()

    def poll(self) -> DeviceReading:
        pg = self._pygame
        pygame_host.dispatch()
        while self._inbox:
            event = self._inbox.popleft()
            if event.type == pg.KEYDOWN:
                self._down.add(event.key)
            elif event.type == pg.KEYUP:
                self._down.discard(event.key)
            else:
                self._down.clear()  # focus lost: a key released elsewhere never reports KEYUP
        down = self._down
        axes = tuple(float((p in down) - (m in down)) for p, m in self._axis_keys)
        buttons = tuple(k in down for k in self._button_keys)
        return DeviceReading(time.monotonic_ns(), True, axes, buttons)
