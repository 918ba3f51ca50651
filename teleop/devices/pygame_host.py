"""pygame ownership for the devices and the window view that share one process.

SDL's event queue is process-wide and must be pumped in the thread that initialised pygame.
Several consumers (a gamepad, the keyboard, the window view) each register the event types
they want; whoever calls :func:`dispatch` first in a tick drains the queue into every
consumer's inbox, and events nobody asked for are dropped so the queue never fills up
(SDL drops new events, ours included, once it holds 65535).
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Iterable
from typing import Any

_inboxes: list[tuple[frozenset[int], deque]] = []
_users = 0


def acquire() -> Any:
    """Initialise pygame (joystick, and the display when asked) and count one more user."""
    global _users
    # Headless by default: a machine without a display still gets joystick and keyboard events.
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    # The event queue belongs to the video subsystem; the joystick subsystem needs it too.
    pygame.display.init()
    pygame.joystick.init()
    _users += 1
    return pygame


def release() -> None:
    """One user fewer; pygame is shut down when the last one leaves."""
    global _users
    _users = max(0, _users - 1)
    if _users == 0:
        import pygame

        _inboxes.clear()
        pygame.quit()


def subscribe(types: Iterable[int]) -> deque:
    """Return an inbox that :func:`dispatch` fills with events of ``types``."""
    inbox: deque = deque(maxlen=4096)
    _inboxes.append((frozenset(types), inbox))
    return inbox


def unsubscribe(inbox: deque) -> None:
    _inboxes[:] = [(t, q) for t, q in _inboxes if q is not inbox]


def dispatch() -> None:
    """Drain SDL's queue into the registered inboxes (call from the thread owning pygame)."""
    import pygame

    for event in pygame.event.get():
        for types, inbox in _inboxes:
            if event.type in types:
                inbox.append(event)
