"""The viewer layout a recording opens with: the sensors against the model's band, the
teacher's corrections and when they were applied, and the loop's timing."""

from __future__ import annotations

import rerun.blueprint as rrb


def default_blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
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
        rrb.TimePanel(timeline="tick"),
        collapse_panels=False,
    )
