"""Configuration of the scripted teacher."""

from __future__ import annotations

import math
from dataclasses import dataclass

SCRIPTS = ("balance", "sine", "step", "idle")


@dataclass(frozen=True)
class ScriptedConfig:
    """What the scripted teacher does.

    The teacher's output looks like a Wiimote+Nunchuk held by a person: four axes in
    "controller tilt" units (rad, within [-1, 1]) ordered [roll_left, pitch_left, roll_right,
    pitch_right], and button 0 = the deadman, held only while it intervenes. The profile
    scales the axes into corrections (gamma = 0.1 in scripted_joint).

    Attributes:
        script: "balance" (react to the robot's torso angles, falling back to "sine" while no
            robot state arrives), "sine", "step", or "idle" (never intervenes).
        start_delay_s: no intervention before this time (lets the robot start walking). The
            balance script counts it from the first robot state it receives, the others (and
            balance's fallback while no state arrives) from the teacher's own start.
        window_on_s: length of each intervention window (deadman held).
        window_off_s: pause between windows (deadman released).
        amplitude: peak tilt of the sine/step scripts, in [-1, 1].
        frequency_hz: sine frequency; the step script changes sign once per window.
        gain: balance script, tilt per rad of torso angle (the response opposes the lean).
        reaction_delay_s: balance script, the teacher's reaction time to the robot state.
        state_timeout_s: balance script, robot state older than this counts as absent.
        lean_threshold_rad: balance script, a lean beyond this makes it intervene outside its
            windows too.
    """

    script: str = "balance"
    # Let the walk start before the first correction.
    start_delay_s: float = 1.0
    window_on_s: float = 2.0
    window_off_s: float = 1.0
    amplitude: float = 0.5
    frequency_hz: float = 0.5
    gain: float = 2.0
    # Human reaction time to what the robot does (visual-motor loop, ~150 ms).
    reaction_delay_s: float = 0.15
    state_timeout_s: float = 0.5
    lean_threshold_rad: float = 0.15

    def __post_init__(self) -> None:
        if self.script not in SCRIPTS:
            raise ValueError(f"ScriptedConfig.script = {self.script!r}; allowed: {list(SCRIPTS)}")
        for name in ("start_delay_s", "window_off_s", "reaction_delay_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"ScriptedConfig.{name} = {v}; allowed: >= 0")
        for name in ("window_on_s", "frequency_hz", "state_timeout_s", "lean_threshold_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ScriptedConfig.{name} = {v}; allowed: > 0")
        if not 0 <= self.amplitude <= 1:
            raise ValueError(f"ScriptedConfig.amplitude = {self.amplitude}; allowed: [0, 1]")
        if not math.isfinite(self.gain):
            raise ValueError(f"ScriptedConfig.gain = {self.gain}; allowed: finite")
