"""The viewer layout a recording opens with: the Nao in 3D beside the sensors against the
model's band, the teacher's corrections and when they were applied, and the loop's timing."""

from __future__ import annotations

import rerun.blueprint as rrb

from robot_side.body_log import URDF_ROOT_PATH

# What the 3D view shows: the URDF's visual geometry (its collision shapes would hide it),
# the body's per-tick entities and, in the task domains, the field.
BODY_VIEW_CONTENTS = (
    "+ /**",
    f"- /{URDF_ROOT_PATH}/collision_geometries/**",
    "- /robot/sensors/**", "- /robot/action/**", "- /robot/joints/**", "- /robot/correction/**",
    "- /robot/flags", "- /robot/timing", "- /robot/intake/**", "- /robot/walk/**", "- /teacher/**",
    "- /robot/body/support_foot",
)


def body_view() -> rrb.Spatial3DView:
    # Looking at the robot from its front left, z up, following the torso as it walks.
    eye = rrb.archetypes.EyeControls3D(position=(0.9, 0.7, 0.55), look_target=(0.0, 0.0, 0.22), eye_up=(0, 0, 1),
                                       tracking_entity=f"/{URDF_ROOT_PATH}")
    return rrb.Spatial3DView(origin="/", contents=list(BODY_VIEW_CONTENTS), name="Nao (measured joints)",
                             eye_controls=eye)


def default_blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            body_view(),
            rrb.Grid(
                rrb.TimeSeriesView(origin="robot/sensors/band/AccelerometerX", name="AccX vs model"),
                rrb.TimeSeriesView(origin="robot/sensors/band/AccelerometerY", name="AccY vs model"),
                rrb.TimeSeriesView(origin="robot/sensors/band/AngleX", name="torso roll vs model"),
                rrb.TimeSeriesView(origin="robot/sensors/band/AngleY", name="torso pitch vs model"),
                rrb.TimeSeriesView(
                    origin="/", contents=["robot/correction/received", "robot/correction/applied"],
                    name="correction: received vs applied",
                ),
                rrb.TimeSeriesView(origin="teacher/samples", name="teacher stream (1 kHz)"),
                rrb.TimeSeriesView(origin="robot/flags", name="received / intervening / fallen"),
                rrb.TimeSeriesView(origin="robot/timing", name="loop timing (ms)"),
                grid_columns=2,
            ),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline="tick"),
        collapse_panels=False,
    )
