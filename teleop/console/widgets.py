"""Buttons and the radio arc of the teacher console, with hit-testing (no pygame needed here).

A click is a press and a release on the same enabled widget, as in any toolkit, so a press
that slides off a button does nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Rect:
    x: int
    y: int
    w: int
    h: int

    def contains(self, px: float, py: float) -> bool:
        return self.x <= px < self.x + self.w and self.y <= py < self.y + self.h

    @property
    def centre(self) -> tuple[int, int]:
        return (self.x + self.w // 2, self.y + self.h // 2)

    def as_tuple(self) -> tuple[int, int, int, int]:
        return (self.x, self.y, self.w, self.h)


@dataclass
class Button:
    """A push button; ``name`` is what a click reports."""

    name: str
    label: str
    rect: Rect
    enabled: bool = True
    visible: bool = True

    def hit(self, px: float, py: float) -> bool:
        return self.visible and self.enabled and self.rect.contains(px, py)


@dataclass(frozen=True)
class RadioButton:
    index: int
    centre: tuple[int, int]
    radius: int

    def contains(self, px: float, py: float) -> bool:
        return math.hypot(px - self.centre[0], py - self.centre[1]) <= self.radius


class RadioArc:
    """``n`` radio buttons on a half circle, button 0 at the right (the robot's rightmost
    slot, as the slots are numbered), the last at the left; the robot sits at the centre."""

    def __init__(self, centre: tuple[int, int], arc_radius: int, *, n: int = 9, button_radius: int = 11,
                 bearings_rad: tuple[float, ...] | None = None) -> None:
        self.centre = centre
        self.arc_radius = arc_radius
        if bearings_rad is None:
            bearings_rad = tuple(-math.pi / 2 + math.pi / n * (i + 0.5) for i in range(n))
        self.bearings_rad = tuple(bearings_rad)
        cx, cy = centre
        # Bearing 0 (straight ahead) is up on the screen; positive bearings are to the left.
        self.buttons = tuple(
            RadioButton(i, (int(round(cx - arc_radius * math.sin(b))), int(round(cy - arc_radius * math.cos(b)))),
                        button_radius)
            for i, b in enumerate(self.bearings_rad))
        self.enabled: frozenset[int] = frozenset(range(n))
        self.selected: int | None = None

    def set_enabled(self, indices) -> None:
        self.enabled = frozenset(int(i) for i in indices)

    def button_at(self, px: float, py: float) -> int | None:
        """The button under the point, enabled or not (None if none)."""
        for b in self.buttons:
            if b.contains(px, py):
                return b.index
        return None

    def hit(self, px: float, py: float) -> int | None:
        """The enabled button under the point, or None."""
        i = self.button_at(px, py)
        return i if i is not None and i in self.enabled else None


class ClickTracker:
    """Pairs presses and releases: a click counts only if both land on the same target."""

    def __init__(self) -> None:
        self._pressed: object | None = None

    def press(self, target: object | None) -> None:
        self._pressed = target

    def release(self, target: object | None) -> object | None:
        pressed, self._pressed = self._pressed, None
        return target if target is not None and target == pressed else None
