"""Configuration of the keyboard device."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class KeyboardConfig:
    """Key bindings, by pygame key name (``pygame.key.key_code`` names).

    Attributes:
        axes: per axis a (plus key, minus key) pair; the axis reads +1, -1, or 0 (both/none).
        buttons: key of each button; button 0 is the deadman in the shipped profile.
        window_size: size of the small window that receives the key events (a real display
            gives key events only to a focused window; headless runs use SDL's dummy driver).
    """

    # Axis 0/1: right/left and up/down arrows (left side); axis 2/3: D/A and W/S (right side).
    axes: tuple[tuple[str, str], ...] = (("right", "left"), ("up", "down"), ("d", "a"), ("w", "s"))
    # Button 0 (space) is the deadman: hold it while correcting.
    buttons: tuple[str, ...] = ("space", "return", "q", "e")
    window_size: tuple[int, int] = (360, 80)
