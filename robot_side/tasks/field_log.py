"""The soccer field in Rerun, one frame per decision of a task domain (obstacles, dribbling).

Field frame (``robot_side.link.task_wire``): origin at the centre spot, x towards the
opponent goal, metres; everything lies on z = 0. Timelines: "decision" (sequence: every
decision state logged, a teacher's correction of a decision is a new one) and "field_time"
(the world's simulated time, when known).

    field/lines               static: the field border and both goals
    field/robot/true          ground truth pose (arrow along the heading) -- only with a world
    field/robot/believed      the robot's self-localisation (what it decided from)
    field/obstacles           the obstacles' true footprints -- only with a world
    field/ball/true           the ball -- only with a world
    field/ball/believed       the ball where the robot believes it (perception)
    field/free_space          the 15 free-space slots as rays from the believed pose, their
                              perceived free distance long; slots facing the goal are yellow
    field/action              the chosen action: an arrow to the destination (or along the
                              chosen direction), coloured by who chose it: model (blue),
                              reused correction (orange), teacher (green)
    field/decision            TextLog: decision number, resolution, action and who chose it
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.link.field_geometry import (
    FIELD_LENGTH_M,
    FIELD_WIDTH_M,
    GOAL_WIDTH_M,
    SLOT_CENTRES_RAD,
    FieldTruth,
    Pose2D,
)
from robot_side.link.task_wire import Perception
from robot_side.recording.viewer import LiveSinks, ViewerOptions, live_sinks

SOURCE_COLOURS = {"model": (70, 130, 255), "correction": (255, 150, 30), "teacher": (40, 200, 80)}
_UNKNOWN_SOURCE = (200, 200, 200)
_HEADING_ARROW_M = 0.3
_DIRECTION_ARROW_M = 0.5


def field_blueprint() -> Any:
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="field", name="field (per decision)",
                              eye_controls=rrb.archetypes.EyeControls3D(position=(0.0, -4.5, 5.0),
                                                                      look_target=(0.0, 0.0, 0.0), eye_up=(0, 0, 1))),
            rrb.TextLogView(origin="field/decision", name="decisions"),
            column_shares=[3, 1],
        ),
        rrb.TimePanel(timeline="decision"),
        collapse_panels=False,
    )


def _pose_arrow(pose: Pose2D, length_m: float) -> tuple[list[float], list[float]]:
    return ([pose.x_m, pose.y_m, 0.0],
            [length_m * math.cos(pose.theta_rad), length_m * math.sin(pose.theta_rad), 0.0])


class FieldLog:
    """Writes one field frame per decision to an .rrd and/or live viewers; a no-op without a sink.

    Args:
        record_path: the .rrd to write (None: none).
        viewer: live viewers (``robot_side.recording.viewer``).
        application_id: the Rerun application id.
    """

    def __init__(self, *, record_path: str | Path | None = None, viewer: ViewerOptions = ViewerOptions(),
                 application_id: str = "mrmc-task") -> None:
        self.decisions = 0
        self._rec = None
        self._last_key: tuple[Any, ...] | None = None
        self._live: LiveSinks | None = None  # the live viewers' sinks and the web viewer process
        if record_path is None and not viewer.any:
            return
        import rerun as rr

        self._rr = rr
        rec = rr.RecordingStream(application_id)
        sinks = []
        if record_path is not None:
            Path(record_path).parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(record_path)))
        self._live = live_sinks(rr, viewer)
        sinks.extend(self._live.sinks)
        if not sinks:
            return
        rec.set_sinks(*sinks, default_blueprint=field_blueprint())
        self._rec = rec
        self._log_field()

    @property
    def enabled(self) -> bool:
        return self._rec is not None

    def __enter__(self) -> FieldLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        rec, self._rec = self._rec, None
        if rec is not None:
            rec.flush(timeout_sec=3.0)
            rec.disconnect()
        live, self._live = self._live, None
        if live is not None:
            live.close()

    def _log_field(self) -> None:
        rr, rec = self._rr, self._rec
        hx, hy, gy = FIELD_LENGTH_M / 2, FIELD_WIDTH_M / 2, GOAL_WIDTH_M / 2
        border = [[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0], [-hx, -hy, 0]]
        goals = [[[x, -gy, 0], [x + d, -gy, 0], [x + d, gy, 0], [x, gy, 0]] for x, d in ((hx, 0.3), (-hx, -0.3))]
        rec.log("field/lines", rr.LineStrips3D([border, [[0, -hy, 0], [0, hy, 0]], *goals],
                                               colors=[(230, 230, 230), (230, 230, 230), (250, 220, 40),
                                                       (120, 170, 255)]), static=True)

    def log_decision(self, *, decision_seq: int, perception: Perception, truth: FieldTruth | None,
                     resolution: str, action: str, source: str, destination_xy_m: tuple[float, float] | None,
                     direction_rad: float | None, similarity: float | None = None,
                     time_s: float | None = None) -> None:
        """One decision: what the robot believed and what it chose (and the truth, if known).

        A re-broadcast of the same decision (same number, resolution, action, source) is not
        logged again.
        """
        if self._rec is None:
            return
        key = (decision_seq, resolution, action, source)
        if key == self._last_key:
            return
        self._last_key = key
        rr, rec = self._rr, self._rec
        rec.set_time("decision", sequence=self.decisions)
        if time_s is not None:
            rec.set_time("field_time", duration=float(time_s))
        self.decisions += 1
        believed = perception.believed_pose
        o, v = _pose_arrow(believed, _HEADING_ARROW_M)
        rec.log("field/robot/believed", rr.Arrows3D(origins=[o], vectors=[v], colors=[(120, 170, 255)],
                                                    labels=["believed"]))
        if truth is not None:
            o, v = _pose_arrow(truth.robot_pose, _HEADING_ARROW_M)
            rec.log("field/robot/true", rr.Arrows3D(origins=[o], vectors=[v], colors=[(255, 255, 255)],
                                                    labels=["true"]))
            if truth.obstacles:
                rec.log("field/obstacles", rr.Boxes3D(
                    centers=[[ob.x_m, ob.y_m, 0.15] for ob in truth.obstacles],
                    half_sizes=[[ob.size_x_m / 2, ob.size_y_m / 2, 0.15] for ob in truth.obstacles],
                    colors=[(200, 60, 60)] * len(truth.obstacles)))
            else:
                rec.log("field/obstacles", rr.Clear(recursive=False))
            rec.log("field/ball/true", rr.Points3D([[*truth.ball_xy_m, 0.05]], radii=0.05, colors=[(255, 140, 0)]))
        if perception.ball_relative is not None:
            dist, bearing = perception.ball_relative
            a = believed.theta_rad + bearing
            rec.log("field/ball/believed", rr.Points3D(
                [[believed.x_m + dist * math.cos(a), believed.y_m + dist * math.sin(a), 0.05]],
                radii=0.03, colors=[(255, 200, 120)]))
        else:
            rec.log("field/ball/believed", rr.Clear(recursive=False))
        fs = perception.free_space
        angles = believed.theta_rad + SLOT_CENTRES_RAD
        d = np.asarray(fs.distances_m, dtype=float)
        ends = np.stack([believed.x_m + d * np.cos(angles), believed.y_m + d * np.sin(angles), np.zeros_like(d)], 1)
        start = [believed.x_m, believed.y_m, 0.0]
        rec.log("field/free_space", rr.LineStrips3D(
            [[start, e.tolist()] for e in ends],
            colors=[(250, 220, 40) if g else (110, 110, 110) for g in fs.goal_flags], radii=0.005))
        colour = SOURCE_COLOURS.get(source, _UNKNOWN_SOURCE)
        label = f"{action} ({source})"
        if destination_xy_m is not None:
            vec = [destination_xy_m[0] - believed.x_m, destination_xy_m[1] - believed.y_m, 0.0]
        elif direction_rad is not None:
            a = believed.theta_rad + direction_rad
            vec = [_DIRECTION_ARROW_M * math.cos(a), _DIRECTION_ARROW_M * math.sin(a), 0.0]
        else:
            vec = None
        if vec is not None:
            rec.log("field/action", rr.Arrows3D(origins=[start], vectors=[vec], colors=[colour], labels=[label],
                                                radii=0.015))
        else:
            rec.log("field/action", rr.Clear(recursive=False))
        text = f"decision {decision_seq}: {resolution}: {action}, chosen by the {source}"
        if similarity is not None:
            text += f" (similarity {similarity:.2f})"
        rec.log("field/decision", rr.TextLog(text))
