"""The teacher's live view: raw and conditioned signals, deadman and robot link state.

``terminal`` rewrites one status line on stderr (~10 Hz; one line a second when stderr is
not a terminal, so logs stay readable); ``window`` draws a small pygame window, headless
under SDL's dummy driver, and can save a screenshot when it closes.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TextIO

from robot_side.link.wire import AdviceStep
from teleop.conditioning import Conditioned
from teleop.devices import pygame_host
from teleop.devices.protocol import DeviceReading
from teleop.publisher import LinkState, PublisherStats, why_nothing_applies

VIEWS = ("none", "terminal", "window")


def robot_says(link: LinkState) -> str:
    """What the robot reports about this teacher, in words ('' when all is well)."""
    if link.robot_stopped:
        return "EMERGENCY STOPPED"
    # Why nothing applies though nothing is wrong with this teacher (robot_side.link.wire flags).
    said = why_nothing_applies(link.state)
    if said:
        return said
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


# What the robot state broadcast's sensors are (README "The wire format": the daemon's smoothed
# sensors), with a unit and a half-range for drawing each one.
STATE_SENSORS: tuple[tuple[str, str, float], ...] = (
    ("AccelerometerX", "m/s^2", 6.0), ("AccelerometerY", "m/s^2", 6.0), ("AccelerometerZ", "m/s^2", 6.0),
    ("GyroscopeX", "rad/s", 2.0), ("GyroscopeY", "rad/s", 2.0), ("AngleX", "rad", 0.3), ("AngleY", "rad", 0.3),
)
BAND_K = 3.0


class PhaseBand:
    """Each sensor's mean +- K sigma per walk phase, from the robot states the view has seen.

    The teacher's side has no copy of the robot's sensor model, so the band is what the
    robot looked like at this phase while nobody corrected it and it had not fallen: enough to
    see a sensor leave its usual range. Phases are pooled in bins of ``phase_bin`` ticks (the
    view samples the 50 Hz broadcast at 10 Hz), and a bin needs ``min_samples`` before it
    has a band.
    """

    def __init__(self, n_sensors: int, *, phase_bin: int = 4, min_samples: int = 5, k: float = BAND_K) -> None:
        self.n_sensors = n_sensors
        self.phase_bin = phase_bin
        self.min_samples = min_samples
        self.k = k
        self._stats: dict[int, list[list[float]]] = {}  # bin -> [n, means..., m2s...]
        self._last_sequence: int | None = None

    def update(self, state: object) -> None:
        seq = getattr(state, "sequence", None)
        if seq == self._last_sequence or state.intervening or state.fallen:  # type: ignore[attr-defined]
            self._last_sequence = seq
            return
        self._last_sequence = seq
        values = tuple(state.sensors)[: self.n_sensors]  # type: ignore[attr-defined]
        if len(values) < self.n_sensors:
            return
        n, mean, m2 = self._stats.setdefault(state.walk_phase // self.phase_bin,  # type: ignore[attr-defined]
                                             [[0.0], [0.0] * self.n_sensors, [0.0] * self.n_sensors])
        n[0] += 1
        for i, x in enumerate(values):  # Welford: numerically stable running mean and variance
            delta = x - mean[i]
            mean[i] += delta / n[0]
            m2[i] += delta * (x - mean[i])

    def band(self, phase: int, sensor: int) -> tuple[float, float] | None:
        """(low, high) for ``sensor`` at ``phase``, or None while that phase has too few samples."""
        entry = self._stats.get(phase // self.phase_bin)
        if entry is None or entry[0][0] < self.min_samples:
            return None
        n, mean, m2 = entry[0][0], entry[1][sensor], entry[2][sensor]
        sigma = (m2 / (n - 1)) ** 0.5
        return mean - self.k * sigma, mean + self.k * sigma

    @property
    def phases_with_band(self) -> int:
        return sum(1 for entry in self._stats.values() if entry[0][0] >= self.min_samples)


# Keys in the window while walking -> one advice step (thesis 4.2.2). Steps are small enough
# that a teacher presses a key a few times per iteration of fig. 4.4, as the thesis's teacher did.
ADVICE_KEYS: dict[str, AdviceStep] = {
    "s": AdviceStep("ScaleSwing", 0.9),            # 10 % less lateral swing
    "w": AdviceStep("ChangeFeetDistance", 5.0),    # feet 5 mm farther apart
    "n": AdviceStep("ChangeFeetDistance", -5.0),   # feet 5 mm closer
    "u": AdviceStep("ChangeArms", 0.05),           # arms up 0.05 rad
    "j": AdviceStep("ChangeArms", -0.05),          # arms down 0.05 rad
}


def advice_legend(reserved_keys: frozenset[str] = frozenset()) -> list[str]:
    """The advice keys, one entry each (the window wraps them to its width); keys the device
    steers with are listed as off."""
    entries = [f"{k}: {step.operator}({step.argument:+g})" for k, step in ADVICE_KEYS.items()
               if k not in reserved_keys]
    taken = sorted(set(ADVICE_KEYS) & set(reserved_keys))
    if taken:
        entries.append(f"(off: {', '.join(taken)} steer the keyboard device)")
    return entries


class WindowView:
    """A pygame window: what the teacher sends (raw and conditioned bars) and what the robot
    reports back (tick, walk phase, its sensors against their band, the applied correction)."""

    def __init__(self, names: tuple[str, ...], *, size: tuple[int, int] = (820, 640),
                 screenshot: str | None = None, on_quit: Callable[[], None] | None = None,
                 full_scale: tuple[float, ...] | None = None, reserved_keys: frozenset[str] = frozenset()) -> None:
        self.names = names
        self.size = size
        # Keys the input device steers with (UsesKeys): never also advice.
        self.reserved_keys = frozenset(reserved_keys)
        self.screenshot = screenshot
        self.on_quit = on_quit
        self.full_scale = full_scale or (0.2,) * len(names)
        self.frames = 0
        self.band = PhaseBand(len(STATE_SENSORS))
        self._cycle_length = 0  # the largest walk phase seen + 1
        self._pg = pygame_host.acquire()
        pg = self._pg
        pg.font.init()
        self._font = pg.font.Font(None, 20)
        self._small = pg.font.Font(None, 17)
        self._surface = pg.display.get_surface()
        if self._surface is None or self._surface.get_size() != size:
            self._surface = pg.display.set_mode(size)
        pg.display.set_caption("mrmc teleop")
        self._inbox = pygame_host.subscribe((pg.QUIT,))
        # Advice steps by key while the robot walks (ADVICE_KEYS).
        self._keys = pygame_host.subscribe((pg.KEYDOWN,))
        self._advice: list[AdviceStep] = []

    def _text(self, text: str, xy: tuple[int, int], colour: tuple[int, int, int] = (230, 230, 230), *,
              small: bool = False) -> None:
        self._surface.blit((self._small if small else self._font).render(text, True, colour), xy)

    def _bar(self, y: int, label: str, value: float, full: float, colour: tuple[int, int, int]) -> None:
        pg, s = self._pg, self._surface
        w = self.size[0]
        x0, x1 = 230, w - 20
        mid = (x0 + x1) // 2
        pg.draw.rect(s, (50, 50, 50), (x0, y, x1 - x0, 14))
        frac = max(-1.0, min(1.0, value / full)) if full else 0.0
        length = int(frac * (x1 - x0) / 2)
        pg.draw.rect(s, colour, (min(mid, mid + length), y, abs(length), 14))
        pg.draw.line(s, (200, 200, 200), (mid, y - 2), (mid, y + 16))
        self._text(f"{label} {value:+.3f}", (8, y))

    def _sensor_strip(self, y: int, index: int, value: float, phase: int) -> None:
        """One sensor: its value as a marker on a strip, the band at this phase shaded behind it."""
        pg, s = self._pg, self._surface
        name, unit, half = STATE_SENSORS[index]
        band = self.band.band(phase, index)
        centre = (band[0] + band[1]) / 2 if band is not None else value
        x0, x1 = 230, self.size[0] - 20

        def x_of(v: float) -> int:
            return int(x0 + (max(-1.0, min(1.0, (v - centre) / half)) + 1.0) / 2 * (x1 - x0))

        pg.draw.rect(s, (50, 50, 50), (x0, y, x1 - x0, 14))
        inside = True
        if band is not None:
            lo, hi = x_of(band[0]), x_of(band[1])
            pg.draw.rect(s, (70, 90, 120), (lo, y, max(1, hi - lo), 14))
            inside = band[0] <= value <= band[1]
        pg.draw.rect(s, (60, 200, 90) if inside else (230, 60, 60), (x_of(value) - 2, y - 2, 5, 18))
        self._text(f"{name} {value:+.2f} {unit}", (8, y), (230, 230, 230) if inside else (255, 120, 120))

    def _robot_state(self, y: int, link: LinkState) -> int:
        state = link.state
        self._text("robot (its state broadcast)", (8, y), (160, 200, 255))
        y += 22
        if state is None or not link.up:
            self._text("no robot state received" if state is None else "robot state is stale (link down)",
                       (8, y), (255, 120, 120))
            return y + 22
        self.band.update(state)
        self._cycle_length = max(self._cycle_length, state.walk_phase + 1)
        flags = ("   teacher INTERVENING" if state.intervening else "   no teacher") + \
            ("   FALLEN" if state.fallen else "")
        self._text(f"tick {state.tick}{flags}", (8, y), (255, 120, 120) if state.fallen else (230, 230, 230))
        y += 22
        self._text(f"walk phase {state.walk_phase} (0..{self._cycle_length - 1} seen)", (8, y))
        pg, s = self._pg, self._surface
        x0, x1 = 230, self.size[0] - 20
        pg.draw.rect(s, (50, 50, 50), (x0, y, x1 - x0, 14))
        frac = (state.walk_phase + 1) / max(1, self._cycle_length)
        pg.draw.rect(s, (120, 120, 200), (x0, y, int(frac * (x1 - x0)), 14))
        y += 22
        for i, value in enumerate(tuple(state.sensors)[: len(STATE_SENSORS)]):
            self._sensor_strip(y, i, value, state.walk_phase)
            y += 20
        self._text(f"band: mean +-{BAND_K:g} sigma at this phase of the states seen without a teacher "
                   f"({self.band.phases_with_band} phase bins so far); red: outside it", (8, y), (160, 160, 170),
                   small=True)
        y += 20
        for name, v, full in zip(self.names, state.action, self.full_scale):
            self._bar(y, f"applied {name}", v, full, (200, 110, 220))
            y += 22
        return y

    def legend_lines(self) -> list[str]:
        """The advice keys, wrapped over as many lines as the window's width needs (nothing cut off)."""
        width = self.size[0] - 16
        lines, line = [], "advice keys:"
        for entry in advice_legend(self.reserved_keys):
            candidate = f"{line}   {entry}"
            if self._small.size(candidate)[0] > width and line != "advice keys:":
                lines.append(line)
                line = "   " + entry
            else:
                line = candidate
        lines.append(line)
        return lines

    def legend_width(self, line: str) -> int:
        return self._small.size(line)[0]

    def _legend(self) -> int:
        """Draw the legend at the bottom; returns its top."""
        lines = self.legend_lines()
        top = y = self.size[1] - 18 * len(lines) - 4
        for text in lines:
            self._text(text, (8, y), (160, 160, 170), small=True)
            y += 18
        return top

    def update(self, reading: DeviceReading, conditioned: Conditioned, link: LinkState,
               stats: PublisherStats) -> None:
        pg = self._pg
        pygame_host.dispatch()
        if self._inbox:
            self._inbox.clear()
            if self.on_quit is not None:
                self.on_quit()
        while self._keys:
            key = self._keys.popleft().unicode or ""
            op = None if key in self.reserved_keys else ADVICE_KEYS.get(key)
            if op is not None:
                self._advice.append(op)
        s = self._surface
        s.fill((20, 20, 28))
        dm_colour = (40, 180, 60) if conditioned.deadman else (170, 40, 40)
        pg.draw.rect(s, dm_colour, (8, 8, 120, 22))
        self._text("DEADMAN" if conditioned.deadman else "no deadman", (14, 12), (255, 255, 255))
        link_text = (f"link up ({(link.last_state_age_s or 0) * 1e3:.0f} ms)" if link.up else "link down")
        if not conditioned.connected:
            link_text += " | DEVICE GONE"
        self._text(f"{link_text} | sent {stats.sent} late {stats.late}", (140, 12))
        y = 40
        self._text("teacher (what is sent)", (8, y), (160, 200, 255))
        y += 22
        for name, raw in zip(self.names, conditioned.raw):
            self._bar(y, f"raw {name}", raw, 1.0, (90, 140, 220))
            y += 22
        for name, v, full in zip(self.names, conditioned.values, self.full_scale):
            self._bar(y, name, v, full, (230, 170, 50))
            y += 22
        self._robot_state(y + 4, link)
        legend_top = self._legend()
        said = robot_says(link) if link.up else ""
        if said:  # above the legend, never over it
            pg.draw.rect(s, (200, 40, 40), (8, legend_top - 24, self.size[0] - 16, 20))
            self._text(said, (14, legend_top - 22), (255, 255, 255))
        pg.display.flip()
        self.frames += 1

    def take_advice(self) -> list[AdviceStep]:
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
              full_scale: tuple[float, ...] | None = None, reserved_keys: frozenset[str] = frozenset()):
    """A view by name (``VIEWS``), or None for "none"; ``reserved_keys``: the device's own keys."""
    if kind == "none":
        return None
    if kind == "terminal":
        return TerminalView(names)
    if kind == "window":
        return WindowView(names, screenshot=screenshot, on_quit=on_quit, full_scale=full_scale,
                          reserved_keys=reserved_keys)
    raise ValueError(f"--view {kind!r}; allowed: {list(VIEWS)}")
