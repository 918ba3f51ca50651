"""In-process teaching sessions: the simulated Nao walks its cycle, the scripted teacher corrects.

This is the live path of thesis fig. 4.8 collapsed into one process for fast experiments:

    walk controller (playback wc(t) + the teacher's correction, joint space eqs. 4.1/4.2 or
    task space FK/IK) -> SimNaoEndpoint -> ground truth -> the teacher (delay, tremor, lapses)

The robot side is the daemon's own :class:`~robot_side.walk.controller.MCWalkController`: it
sees only its :class:`SensorFrame`; the teacher sees only ground truth (through the episode's
observer). While the teacher holds the deadman its newest correction is applied on every tick
(the live daemon's default: the newest sample each tick, m = 1), and the session is recorded as
a :class:`tools.logs.walk_log.WalkSessionLog` with the same per-tick arrays a daemon log yields.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from robot_side.endpoints.protocol import GroundTruth, SensorFrame
from robot_side.link.vocabulary import MODEL_SENSOR_NAMES, model_sensor_vector, signal_names
from robot_side.walk.controller import DEFAULT_BLEND_TICKS, MCWalkController
from robot_side.walk.cycle import WalkCycle
from sim_bridge.episodes import engine_stand_pose_rad, run_episode
from teleop.teachers.walk_teacher import (
    WalkTeacher,
    WalkTeacherConfig,
    observation_from_truth,
)
from tools.logs.walk_log import WalkSessionLog

TICK_S = 0.02


class TeachingController:
    """The walk controller with the teacher's newest correction (while the deadman is held), recorded.

    An episode controller (``command(frame, tick)``) and, through :meth:`observe`, the episode's
    observer that hands ground truth to the teacher.
    """

    def __init__(self, cycle: WalkCycle, teacher: WalkTeacher, *, start_posture_rad: np.ndarray,
                 blend_ticks: int = DEFAULT_BLEND_TICKS, max_abs: float | None = None) -> None:
        self.teacher = teacher
        self.space = teacher.config.space
        self.controller = MCWalkController(cycle, teacher_space=self.space, teacher_max_abs=max_abs,
                                           start_posture_rad=start_posture_rad, blend_ticks=blend_ticks)
        width = len(signal_names(self.space))
        self._latest: tuple[np.ndarray, bool] = (np.zeros(width), False)
        self.rows: dict[str, list[Any]] = {k: [] for k in (
            "tick", "time_s", "phase", "sensors_raw", "sensors_smoothed", "received", "intervening",
            "applied", "fallen")}

    def command(self, frame: SensorFrame, tick: int) -> np.ndarray:
        corr, deadman = self._latest
        step = self.controller.step(frame, corr if deadman else None, tick)
        r = self.rows
        r["tick"].append(tick)
        r["time_s"].append(tick * TICK_S)
        r["phase"].append(step.phase)
        r["sensors_raw"].append(model_sensor_vector(frame))
        r["sensors_smoothed"].append(step.sensors)
        r["received"].append(np.array(corr, dtype=float) if deadman else np.full(len(corr), np.nan))
        r["intervening"].append(bool(deadman))
        r["applied"].append(step.applied_signals)
        r["fallen"].append(False)
        return step.command

    def observe(self, tick: int, frame: SensorFrame, command: np.ndarray, truth: GroundTruth) -> None:
        t_s = (tick + 1) * TICK_S
        out = self.teacher.step(t_s, observation_from_truth(t_s, truth))
        self._latest = (out.corrections, out.deadman)
        if truth.fallen and self.rows["fallen"]:
            self.rows["fallen"][-1] = True

    def session_log(self, source: str) -> WalkSessionLog:
        """The recorded session as a :class:`tools.logs.walk_log.WalkSessionLog`."""
        r = self.rows
        width = len(signal_names(self.space))
        return WalkSessionLog(
            source=source,
            tick=np.asarray(r["tick"], dtype=np.int64),
            time_s=np.asarray(r["time_s"], dtype=float),
            phase=np.asarray(r["phase"], dtype=np.int64),
            sensors_raw=np.asarray(r["sensors_raw"], dtype=float).reshape(-1, len(MODEL_SENSOR_NAMES)),
            sensors_smoothed=np.asarray(r["sensors_smoothed"], dtype=float).reshape(-1, len(MODEL_SENSOR_NAMES)),
            received=np.asarray(r["received"], dtype=float).reshape(-1, width),
            intervening=np.asarray(r["intervening"], dtype=bool),
            applied=np.asarray(r["applied"], dtype=float).reshape(-1, width),
            space=self.space,
            fallen=np.asarray(r["fallen"], dtype=bool),
        )


@dataclass(frozen=True)
class TeachingResult:
    """One teaching session: the episode's result, the recorded log and the teacher's counters
    (and, in ``cost_s``, where the episode's wall time went: :class:`sim_bridge.episodes.EpisodeResult`)."""

    seed: int
    distance_m: float
    fell: bool
    time_s: float
    log: WalkSessionLog
    interventions: int
    lapses: int
    cost_s: dict[str, float] = field(default_factory=dict, compare=False, repr=False)

    def summary(self) -> dict[str, Any]:
        n = len(self.log)
        return {"seed": self.seed, "distance_m": self.distance_m, "fell": self.fell, "time_s": self.time_s,
                "ticks": n, "intervening_ticks": int(np.sum(self.log.intervening)),
                "interventions": self.interventions, "lapses": self.lapses}


def run_teaching_session(cycle: WalkCycle, *, seed: int, config: WalkTeacherConfig | None = None,
                         max_seconds: float = 60.0, uncertainty: Any = "default",
                         max_abs: float | None = None) -> TeachingResult:
    """One in-process teaching session on ``seed`` (the teacher's own randomness follows ``seed`` too)."""
    config = replace(config or WalkTeacherConfig(), seed=int(seed))
    teacher = WalkTeacher(config)
    posture = engine_stand_pose_rad()
    ctl = TeachingController(cycle, teacher, start_posture_rad=posture, max_abs=max_abs)
    res = run_episode(ctl, seed=int(seed), uncertainty=uncertainty, max_seconds=max_seconds,
                      initial_posture_rad=posture, observer=ctl.observe)
    return TeachingResult(seed=int(seed), distance_m=res.distance_m, fell=res.fell, time_s=res.time_s,
                          log=ctl.session_log(f"teaching:seed={seed}:space={config.space}"),
                          interventions=teacher.intervention_count, lapses=teacher.lapse_count,
                          cost_s=res.cost_s)
