"""The viewer layout a recording opens with, read at a glance on a laptop screen.

Four rooms, no more: the Nao in 3D with its correction arrows (left half); on the right, the
teacher's correction as received against what was applied, the two sensors the correction
policies read (the smoothed accelerometer X and Y, thesis 4.3) inside the model's band, and
the loop's timing. The side panels start collapsed and the time panel shows only its bar, so
the views get the screen; the time axis is the session's "time" (seconds), the plots show the
last WINDOW_S seconds (the band plots BAND_WINDOW_S), and the view opens following the newest tick.

Rerun's plots have no axis-label setting, so each title carries the unit of its y axis. A
legend always sits over the plot (a corner of it, whatever the data), so no plot has one: each
title names its colours, and hovering a line names it too.
"""

from __future__ import annotations

import rerun as rr
import rerun.blueprint as rrb

from robot_side.recording.body_log import CORRECTION_ARROW_GAIN, CORRECTION_PATH, URDF_ROOT_PATH
from robot_side.link.vocabulary import signal_names

# What the 3D view shows: the URDF's visual geometry (its collision shapes would hide it),
# the body's per-tick entities and, in the task domains, the field.
BODY_VIEW_CONTENTS = (
    "+ /**",
    f"- /{URDF_ROOT_PATH}/collision_geometries/**",
    "- /robot/sensors/**", "- /robot/action/**", "- /robot/joints/**", "- /robot/correction/**",
    "- /robot/flags", "- /robot/timing", "- /robot/intake/**", "- /robot/walk/**", "- /teacher/**",
    "- /robot/body/support_foot", "- /robot/lease", "- /robot/stop",
)
# The sensors of the policy's state (robot_side.walk.policies.NF_STATE), as logged with their band.
POLICY_SENSORS = (("AccelerometerX", "smoothed AccX"), ("AccelerometerY", "smoothed AccY"))
TIMELINE = "time"
# The plots show the last WINDOW_S seconds up to the time cursor: "now" at a glance, whatever the
# session's length (a 20 s walk's band is a grey blur over its whole length); scrub to see more.
# The band plots, three walk cycles (a cycle is 52 ticks, ~1 s): the band's shape over the phase shows.
WINDOW_S, BAND_WINDOW_S = 8.0, 3.0


def _recent(seconds: float = WINDOW_S) -> rr.VisibleTimeRange:
    return rr.VisibleTimeRange(TIMELINE, start=rr.TimeRangeBoundary.cursor_relative(seconds=-seconds),
                               end=rr.TimeRangeBoundary.cursor_relative())

# Colours: the applied correction bright, what was received the same hue, faint; the smoothed
# sensor orange on a grey band.
_CHANNEL_COLOURS = ((230, 80, 80), (80, 160, 240), (240, 190, 60), (110, 210, 120))
_CHANNEL_COLOUR_NAMES = ("red", "blue", "yellow", "green")
_SHORT = {"C_roll_left": "roll L", "C_pitch_left": "pitch L", "C_roll_right": "roll R", "C_pitch_right": "pitch R",
          "C_x_left": "x L", "C_y_left": "y L", "C_x_right": "x R", "C_y_right": "y R"}
_FAINT = 110
_SMOOTHED, _MEAN, _EDGE = (255, 150, 40), (150, 150, 150), (95, 95, 95)
_UNITS = {"joint": "rad", "task": "m"}


def body_view(correction_space: str = "joint") -> rrb.Spatial3DView:
    # Looking at the robot from its front left, z up, following the torso as it walks.
    eye = rrb.archetypes.EyeControls3D(position=(0.9, 0.7, 0.55), look_target=(0.0, 0.0, 0.22), eye_up=(0, 0, 1),
                                       tracking_entity=f"/{CORRECTION_PATH}")
    gain = CORRECTION_ARROW_GAIN[correction_space]
    return rrb.Spatial3DView(origin="/", contents=list(BODY_VIEW_CONTENTS), eye_controls=eye,
                             name=f"Nao: measured joints, correction arrows x{gain:g}")


def correction_view(correction_space: str = "joint") -> rrb.TimeSeriesView:
    names = signal_names(correction_space)
    applied = rr.SeriesLines(names=[f"applied {n}" for n in names], colors=list(_CHANNEL_COLOURS), widths=2.0)
    received = rr.SeriesLines(names=[f"received {n}" for n in names], widths=1.0,
                              colors=[(*c, _FAINT) for c in _CHANNEL_COLOURS])
    key = ", ".join(f"{_SHORT.get(n, n)} {c}" for n, c in zip(names, _CHANNEL_COLOUR_NAMES))
    return rrb.TimeSeriesView(
        origin="/", contents=["/robot/correction/applied", "/robot/correction/received"],
        name=f"correction ({_UNITS[correction_space]}) applied: {key}; faint: received",
        overrides={"/robot/correction/applied": applied, "/robot/correction/received": received},
        plot_legend=rrb.PlotLegend(visible=False), time_ranges=_recent(),
    )


def band_view(sensor: str, label: str) -> rrb.TimeSeriesView:
    path = f"/robot/sensors/band/{sensor}"
    lines = rr.SeriesLines(names=["smoothed", "model mean", "mean - std", "mean + std"],
                           colors=[_SMOOTHED, _MEAN, _EDGE, _EDGE], widths=[2.0, 1.0, 1.0, 1.0])
    return rrb.TimeSeriesView(origin=path, name=f"{label} (m/s²), band grey",
                              overrides={path: lines}, plot_legend=rrb.PlotLegend(visible=False),
                              time_ranges=_recent(BAND_WINDOW_S))


def timing_view() -> rrb.TimeSeriesView:
    # period_error_ms is period_ms - 20: the same line shifted, left out.
    lines = rr.SeriesLines(names=["period", "period error", "tick work", "logging"],
                           colors=[(200, 200, 200), (0, 0, 0), _CHANNEL_COLOURS[2], _CHANNEL_COLOURS[1]],
                           visible_series=[True, False, True, True])
    return rrb.TimeSeriesView(origin="/robot/timing", name="loop timing (ms): period white, tick work yellow, "
                              "logging blue", overrides={"/robot/timing": lines}, plot_legend=rrb.PlotLegend(visible=False),
                              time_ranges=_recent())


def default_blueprint(correction_space: str = "joint") -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            body_view(correction_space),
            rrb.Vertical(
                correction_view(correction_space),
                rrb.Horizontal(*(band_view(sensor, label) for sensor, label in POLICY_SENSORS)),
                timing_view(),
                row_shares=[4, 3, 2],
            ),
            column_shares=[4, 5],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE, play_state="following"),
    )
