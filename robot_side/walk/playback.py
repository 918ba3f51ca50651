"""Open-loop playback of a walk cycle: the walk's M+C *model* (thesis 4.2.1).

The model is the captured cycle wc_j(t) played back in a loop at the control rate; it reads
no sensors. A correction, when there is one, is added to ``command()`` by the caller.
"""

from __future__ import annotations

import numpy as np

from robot_side.walk.cycle import WalkCycle


class OpenLoopPlayback:
    """wc(t) for the current phase t, and t <- (t + 1) mod T on ``advance()``."""

    def __init__(self, cycle: WalkCycle, phase: int = 0) -> None:
        self._cycle = cycle
        self._phase = int(phase) % cycle.length

    @property
    def cycle(self) -> WalkCycle:
        return self._cycle

    @property
    def phase(self) -> int:
        """The walk phase t in [0, T)."""
        return self._phase

    @property
    def length(self) -> int:
        """T, ticks per cycle."""
        return self._cycle.length

    def command(self) -> np.ndarray:
        """The model action for this phase: a copy of the (26,) body-order command wc(t)."""
        return np.array(self._cycle.command(self._phase), dtype=float)

    def advance(self) -> None:
        self._phase = (self._phase + 1) % self._cycle.length

    def reset(self, phase: int = 0) -> None:
        self._phase = int(phase) % self._cycle.length


def blend_in(start_rad: np.ndarray, target_rad: np.ndarray, tick: int, blend_ticks: int) -> np.ndarray:
    """A smooth (raised-cosine) move from a posture into the cycle: ``target`` once ``tick + 1 >= blend_ticks``.

    Starting the playback straight from a standing posture would jump the joints to wc(0);
    blending over about a second first keeps the robot from falling at once. (The weight is
    computed as pi * (tick + 1) / blend_ticks, in that order: the simulated walk is chaotic
    enough that the last bit of a blend weight changes where an episode ends.)
    """
    if blend_ticks <= 0 or tick + 1 >= blend_ticks:
        a = 1.0
    else:
        a = 0.5 - 0.5 * np.cos(np.pi * (tick + 1) / blend_ticks)
    return (1.0 - a) * np.asarray(start_rad, dtype=float) + a * np.asarray(target_rad, dtype=float)
