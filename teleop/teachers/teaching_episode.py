"""In-process teaching sessions: the simulated Nao walks its cycle, the scripted teacher corrects.

This is the live path of thesis fig. 4.8 collapsed into one process for fast experiments:

    playback wc(t) -> + teacher's correction (joint space, eqs. 4.1/4.2, or task space, FK/IK)
                   -> SimNaoEndpoint -> ground truth -> the teacher (delay, tremor, lapses)

The robot side sees only its :class:`SensorFrame` (smoothed with the running mean, window 5,
for the log as the daemon does); the teacher sees only ground truth (through the episode's
observer). While the teacher holds the deadman its newest correction is applied on every tick
(the live daemon's behaviour: the newest sample each tick), and the session is recorded as a
:class:`tools.walk_log.WalkSessionLog` with the same per-tick arrays a daemon log yields.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from robot_side.endpoint import GroundTruth, SensorFrame
from robot_side.smoothing import RunningMean
from robot_side.walk.cycle import MODEL_SENSOR_NAMES, WalkCycle
from robot_side.walk.joint_space import joint_space_deltas
from robot_side.walk.playback import OpenLoopPlayback
from robot_side.walk.task_space import task_space_command
from teleop.teachers.walk_teacher import (
    WalkTeacher,
    WalkTeacherConfig,
    observation_from_truth,
)

TICK_S = 0.02
BLEND_TICKS = 50


def _sensor_vector(frame: SensorFrame) -> np.ndarray:
    return np.concatenate([
        np.asarray(frame.accelerometer_mps2, dtype=float),
        np.asarray(frame.gyroscope_radps, dtype=float)[:2],
        np.asarray(frame.torso_angle_rad, dtype=float),
    ])


class TeachingController:
    """Playback + the teacher's newest correction (applied while the deadman is held) + recording.

    An episode controller (``command(frame, tick)``) and, through :meth:`observe`, the episode's
    observer that hands ground truth to the teacher.
    """

    def __init__(self, cycle: WalkCycle, teacher: WalkTeacher, *, start_posture_rad: np.ndarray,
                 blend_ticks: int = BLEND_TICKS, max_abs: float | None = None) -> None:
        self.cycle = cycle
        self.teacher = teacher
        self.space = teacher.config.space
        self.playback = OpenLoopPlayback(cycle)
        self.smoother = RunningMean(len(MODEL_SENSOR_NAMES), window=5)
        self._start = np.asarray(start_posture_rad, dtype=float)
        self._blend_ticks = int(blend_ticks)
        self._max_abs = max_abs
        self._latest: tuple[np.ndarray, bool] = (np.zeros(4), False)
        self.rows: dict[str, list[Any]] = {k: [] for k in (
            "tick", "time_s", "phase", "sensors_raw", "sensors_smoothed", "received", "intervening",
            "applied", "fallen")}

    def command(self, frame: SensorFrame, tick: int) -> np.ndarray:
        raw = _sensor_vector(frame)
        smoothed = self.smoother.update(raw)
        corr, deadman = self._latest
        if tick < self._blend_ticks:
            a = 0.5 - 0.5 * np.cos(np.pi * (tick + 1) / self._blend_ticks)
            model = (1.0 - a) * self._start + a * self.playback.command()
            phase = -1
        else:
            phase = self.playback.phase
            model = self.playback.command()
            self.playback.advance()
        applied = np.zeros(4)
        out = model
        if deadman and phase >= 0:
            applied = np.array(corr, dtype=float)
            if self._max_abs is not None:
                applied = np.clip(applied, -self._max_abs, self._max_abs)
            out = model + joint_space_deltas(applied) if self.space == "joint" else task_space_command(model, applied)
        r = self.rows
        r["tick"].append(tick)
        r["time_s"].append(tick * TICK_S)
        r["phase"].append(phase)
        r["sensors_raw"].append(raw)
        r["sensors_smoothed"].append(np.array(smoothed, dtype=float))
        r["received"].append(np.array(corr, dtype=float) if deadman else np.full(4, np.nan))
        r["intervening"].append(bool(deadman))
        r["applied"].append(applied)
        r["fallen"].append(False)
        return out

    def observe(self, tick: int, frame: SensorFrame, command: np.ndarray, truth: GroundTruth) -> None:
        t_s = (tick + 1) * TICK_S
        out = self.teacher.step(t_s, observation_from_truth(t_s, truth))
        self._latest = (out.corrections, out.deadman)
        if truth.fallen and self.rows["fallen"]:
            self.rows["fallen"][-1] = True

    def session_log(self, source: str):
        """The recorded session as a :class:`tools.walk_log.WalkSessionLog`."""
        from tools.walk_log import WalkSessionLog

        r = self.rows
        return WalkSessionLog(
            source=source,
            tick=np.asarray(r["tick"], dtype=np.int64),
            time_s=np.asarray(r["time_s"], dtype=float),
            phase=np.asarray(r["phase"], dtype=np.int64),
            sensors_raw=np.asarray(r["sensors_raw"], dtype=float).reshape(-1, len(MODEL_SENSOR_NAMES)),
            sensors_smoothed=np.asarray(r["sensors_smoothed"], dtype=float).reshape(-1, len(MODEL_SENSOR_NAMES)),
            received=np.asarray(r["received"], dtype=float).reshape(-1, 4),
            intervening=np.asarray(r["intervening"], dtype=bool),
            applied=np.asarray(r["applied"], dtype=float).reshape(-1, 4),
            space=self.space,
            fallen=np.asarray(r["fallen"], dtype=bool),
        )


@dataclass(frozen=True)
class TeachingResult:
    """One teaching session: the episode's result, the recorded log and the teacher's counters."""

    seed: int
    distance_m: float
    fell: bool
    time_s: float
    log: Any  # tools.walk_log.WalkSessionLog
    interventions: int
    lapses: int

    def summary(self) -> dict[str, Any]:
        n = len(self.log)
        return {"seed": self.seed, "distance_m": self.distance_m, "fell": self.fell, "time_s": self.time_s,
                "ticks": n, "intervening_ticks": int(np.sum(self.log.intervening)),
                "interventions": self.interventions, "lapses": self.lapses}


def run_teaching_session(cycle: WalkCycle, *, seed: int, config: WalkTeacherConfig | None = None,
                         max_seconds: float = 60.0, uncertainty: Any = "default",
                         max_abs: float | None = None) -> TeachingResult:
    """One in-process teaching session on ``seed`` (the teacher's own randomness follows ``seed`` too)."""
    from sim_bridge.episodes import engine_stand_pose_rad, run_episode

    config = replace(config or WalkTeacherConfig(), seed=int(seed))
    teacher = WalkTeacher(config)
    posture = engine_stand_pose_rad()
    ctl = TeachingController(cycle, teacher, start_posture_rad=posture, max_abs=max_abs)
    res = run_episode(ctl, seed=int(seed), uncertainty=uncertainty, max_seconds=max_seconds,
                      initial_posture_rad=posture, observer=ctl.observe)
    return TeachingResult(seed=int(seed), distance_m=res.distance_m, fell=res.fell, time_s=res.time_s,
                          log=ctl.session_log(f"teaching:seed={seed}:space={config.space}"),
                          interventions=teacher.intervention_count, lapses=teacher.lapse_count)
