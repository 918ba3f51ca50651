"""The teacher's live view: raw and conditioned signals, deadman and robot link state.

``terminal`` rewrites one status line on stderr (~10 Hz; one line a second when stderr is
not a terminal, so logs stay readable); ``window`` draws a small pygame window, headless
under SDL's dummy driver, and can save a screenshot when it closes.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TextIO

from robot_side.walk.advice import ADVICE_KEYS, advice_for_key
from teleop.conditioning import Conditioned
from teleop.devices import pygame_host
from teleop.devices.protocol import DeviceReading
from teleop.publisher import LinkState, PublisherStats

VIEWS = ("none", "terminal", "window")


def robot_says(link: LinkState) -> str:
    """What the robot reports about this teacher, in words ('' when all is well)."""
    if link.robot_stopped:
        return "EMERGENCY STOPPED"
    if link.held_by_other:
        return f"robot held by another teacher ({link.holder_id:08x})"
    if link.robot_status is not None and link.robot_status not in ("accepted", "holder"):
        return f"robot rejects: {link.robot_status}"
    return ""


def status_line(names: tuple[str, ...], conditioned: Conditioned, link: LinkState,
                stats: PublisherStats) -> str:
    """The one-line summary both views show."""
    dm = "DEADMAN" if conditioned.deadman else "no-deadman"
    dev = "" if conditioned.connected else " DEVICE-GONE"
    if link.up:
        ln = f"link up ({(link.last_state_age_s or 0) * 1e3:.0f} ms)"
        if link.robot_fallen:
            ln += " FALLEN"
        said = robot_says(link)
        if said:
            ln += f" {said}"
    else:
        ln = "link down"
    raw = " ".join(f"{v:+.2f}" for v in conditioned.raw)
    val = " ".join(f"{n}={v:+.3f}" for n, v in zip(names, conditioned.values))
    return f"[{dm}{dev}] {ln} | raw {raw} | {val} | sent {stats.sent} late {stats.late}"


class TerminalView:
    """One status line on stderr."""

    def __init__(self, names: tuple[str, ...], *, stream: TextIO | None = None) -> None:
        self.names = names
        self.stream = stream or sys.stderr
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._n = 0
        self.lines = 0

    def update(self, reading: DeviceReading, conditioned: Conditioned, link: LinkState,
               stats: PublisherStats) -> None:
        self._n += 1
        line = status_line(self.names, conditioned, link, stats)
        if self._tty:
            self.stream.write("\r\x1b[K" + line)
        elif self._n % 10 == 1:
            self.stream.write(line + "\n")
        else:
            return
        self.stream.flush()
        self.lines += 1

    def close(self) -> None:
        if self._tty:
            self.stream.write("\n")
            self.stream.flush()


class WindowView:
    """A pygame window with one bar per raw and conditioned signal."""

    def __init__(self, names: tuple[str, ...], *, size: tuple[int, int] = (640, 260),
                 screenshot: str | None = None, on_quit: Callable[[], None] | None = None,
                 full_scale: tuple[float, ...] | None = None) -> None:
        self.names = names
        self.size = size
        self.screenshot = screenshot
        self.on_quit = on_quit
        self.full_scale = full_scale or (0.2,) * len(names)
        self.frames = 0
        self._pg = pygame_host.acquire()
        pg = self._pg
        pg.font.init()
        self._font = pg.font.Font(None, 20)
        self._surface = pg.display.get_surface()
        if self._surface is None or self._surface.get_size() != size:
            self._surface = pg.display.set_mode(size)
        pg.display.set_caption("mrmc teleop")
        self._inbox = pygame_host.subscribe((pg.QUIT,))
        # Advice operators by key while the robot walks (robot_side.walk.advice.ADVICE_KEYS).
        self._keys = pygame_host.subscribe((pg.KEYDOWN,))
        self._advice: list[object] = []

    def _bar(self, y: int, label: str, value: float, full: float, colour: tuple[int, int, int]) -> None:
        pg, s = self._pg, self._surface
        w = self.size[0]
        x0, x1 = 170, w - 20
        mid = (x0 + x1) // 2
        pg.draw.rect(s, (50, 50, 50), (x0, y, x1 - x0, 14))
        frac = max(-1.0, min(1.0, value / full)) if full else 0.0
        length = int(frac * (x1 - x0) / 2)
        pg.draw.rect(s, colour, (min(mid, mid + length), y, abs(length), 14))
        pg.draw.line(s, (200, 200, 200), (mid, y - 2), (mid, y + 16))
        s.blit(self._font.render(f"{label} {value:+.3f}", True, (230, 230, 230)), (8, y))

    def update(self, reading: DeviceReading, conditioned: Conditioned, link: LinkState,
               stats: PublisherStats) -> None:
        pg = self._pg
        pygame_host.dispatch()
        if self._inbox:
            self._inbox.clear()
            if self.on_quit is not None:
                self.on_quit()
        while self._keys:
            op = advice_for_key(self._keys.popleft().unicode or "")
            if op is not None:
                self._advice.append(op)
        s = self._surface
        s.fill((20, 20, 28))
        dm_colour = (40, 180, 60) if conditioned.deadman else (170, 40, 40)
        pg.draw.rect(s, dm_colour, (8, 8, 120, 22))
        s.blit(self._font.render("DEADMAN" if conditioned.deadman else "no deadman", True,
                                 (255, 255, 255)), (14, 12))
        link_text = "link up" if link.up else "link down"
        said = robot_says(link) if link.up else ""
        if said:
            pg.draw.rect(s, (200, 40, 40), (8, self.size[1] - 44, self.size[0] - 16, 20))
            s.blit(self._font.render(said, True, (255, 255, 255)), (14, self.size[1] - 42))
        if not conditioned.connected:
            link_text += " | DEVICE GONE"
        s.blit(self._font.render(f"{link_text} | sent {stats.sent} late {stats.late}", True,
                                 (230, 230, 230)), (140, 12))
        y = 44
        for name, raw in zip(self.names, conditioned.raw):
            self._bar(y, f"raw {name}", raw, 1.0, (90, 140, 220))
            y += 22
        for name, v, full in zip(self.names, conditioned.values, self.full_scale):
            self._bar(y, name, v, full, (230, 170, 50))
            y += 22
        keys = "  ".join(f"{k}: {op.name}({next(iter(op.args().values())):+g})" for k, op in ADVICE_KEYS.items())
        s.blit(self._font.render(f"advice keys  {keys}", True, (160, 160, 170)), (8, self.size[1] - 20))
        pg.display.flip()
        self.frames += 1

    def take_advice(self) -> list[object]:
        taken, self._advice = self._advice, []
        return taken

    def close(self) -> None:
        try:
            if self.screenshot and self.frames:
                self._pg.image.save(self._surface, self.screenshot)
        finally:
            pygame_host.unsubscribe(self._inbox)
            pygame_host.unsubscribe(self._keys)
            pygame_host.release()


def make_view(kind: str, names: tuple[str, ...], *, screenshot: str | None = None,
              on_quit: Callable[[], None] | None = None,
              full_scale: tuple[float, ...] | None = None):
    """A view by name (``VIEWS``), or None for "none"."""
    if kind == "none":
        return None
    if kind == "terminal":
        return TerminalView(names)
    if kind == "window":
        return WindowView(names, screenshot=screenshot, on_quit=on_quit, full_scale=full_scale)
    raise ValueError(f"--view {kind!r}; allowed: {list(VIEWS)}")
