"""Configuration of the scripted teacher."""

from __future__ import annotations

from dataclasses import dataclass

from robot_side.common.validation import check_fields, one_of, ranged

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

    script: str = one_of("balance", SCRIPTS)
    # Let the walk start before the first correction.
    start_delay_s: float = ranged(1.0, 0.0, None, "s")
    window_on_s: float = ranged(2.0, 0.0, None, "s", low_open=True)
    window_off_s: float = ranged(1.0, 0.0, None, "s")
    amplitude: float = ranged(0.5, 0.0, 1.0, "tilt")
    frequency_hz: float = ranged(0.5, 0.0, None, "Hz", low_open=True)
    gain: float = ranged(2.0, None, None, "tilt per rad")
    # Human reaction time to what the robot does (visual-motor loop, ~150 ms).
    reaction_delay_s: float = ranged(0.15, 0.0, None, "s")
    state_timeout_s: float = ranged(0.5, 0.0, None, "s", low_open=True)
    lean_threshold_rad: float = ranged(0.15, 0.0, None, "rad", low_open=True)

    def __post_init__(self) -> None:
        check_fields(self)
