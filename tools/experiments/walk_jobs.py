"""The walk experiment's jobs: one typed, picklable description per episode, teaching session or
fit, run in any worker.

A job carries what it needs (the cycle and policy objects themselves, the world), so a worker
loads nothing from disk and keeps no cache between jobs; the same job gives the same episode in
this process, on a local pool or on a cluster. So a job is also its own cache key
(:mod:`tools.result_cache`): the jobs are :func:`~tools.result_cache.cacheable` with the code
they run, :data:`WALK_CODE`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robot_side.walk.cycle import WalkCycle
from sim_bridge.walk_uncertainty import UncertaintyConfig
from tools.result_cache import Cap, cacheable

# The code an episode or a teaching session runs (their code version; a test checks that every
# project module they import is under these, the cache's own module aside: it decides where a
# result is kept, never what it is).
WALK_CODE: tuple[str, ...] = ("robot_side", "sim_bridge", "teleop", "tools/__init__.py",
                              "tools/experiments/__init__.py", "tools/experiments/walk_jobs.py",
                              "tools/experiments/teaching_episode.py", "tools/logs")


def _fell_at_s(result: dict[str, Any]) -> float | None:
    """When an episode ended before its cap: at its fall (None: it walked to the cap)."""
    return float(result["time_s"]) if result["fell"] else None
# The running-mean window of the smoothed sensors (rows recorded for the sensor model).
SENSOR_COLUMNS = 7
# Ticks dropped before a fall when recording the sensor model (2 s): it is of walking without
# balance loss.
DROP_BEFORE_FALL_TICKS = 100


@dataclass(frozen=True)
class EpisodeJob:
    """One evaluation or advice-search episode.

    Attributes:
        key: ``"<case>:<seed>"`` (or a search label), how the driver finds the result again.
        seed: the episode seed (floor, friction, initial warmth, noise).
        cycle: the walk cycle played.
        world: the simulated world, robot seed included.
        max_seconds: the episode cap.
        policy: the correction policy (None: open loop).
        gate: ``"every_nth"`` or ``"anomaly"`` (with a policy).
        every_n_ticks: N of the fixed-interval gate.
        hold: the fixed-interval gate holds the N-th tick's correction until the next.
        k_sigma: K of the anomaly gate.
        band: which sensors the anomaly gate's band is of (``"raw"`` or ``"smoothed"``).
        blend_ticks: the start blend from the stand pose into the cycle.
        record_sensors: return the smoothed sensors per phase (for a sensor model).
    """

    key: str
    seed: int
    cycle: WalkCycle
    world: UncertaintyConfig
    max_seconds: float
    policy: Any | None = None
    gate: str | None = None
    every_n_ticks: int = 26
    hold: bool = True
    k_sigma: float = 3.0
    band: str = "raw"
    blend_ticks: int = 50
    record_sensors: bool = False


@dataclass(frozen=True)
class TeachingJob:
    """One in-process teaching session of the scripted teacher."""

    key: str
    seed: int
    cycle: WalkCycle
    world: UncertaintyConfig
    space: str
    max_seconds: float
    teacher: dict[str, Any] = field(default_factory=dict)


# The cap only stops an episode (sim_bridge.episodes.run_episode: nothing else sees it), so a walk
# that fell is the same walk under any cap it fell within.
@cacheable(*WALK_CODE, cap=Cap("max_seconds", _fell_at_s))
def run_episode_job(job: EpisodeJob) -> dict[str, Any]:
    """Run one :class:`EpisodeJob`; its distance, fall, time, cap, applied ticks (and sensors), and
    where its wall time went (``cost_s``: :class:`sim_bridge.episodes.EpisodeResult`)."""
    from robot_side.walk.controller import MCWalkController
    from sim_bridge.episodes import engine_stand_pose_rad, run_episode

    posture = engine_stand_pose_rad()
    options: dict[str, Any] = {}
    if job.policy is not None:
        options["gate"] = job.gate
        if job.gate == "every_nth":
            options.update(every_n_ticks=job.every_n_ticks, hold=job.hold)
        elif job.gate == "anomaly":
            options.update(k_sigma=job.k_sigma, band=job.band)
    ctl = MCWalkController(job.cycle, job.policy, start_posture_rad=posture, blend_ticks=job.blend_ticks, **options)
    rows: list[tuple[int, np.ndarray]] = []
    applied = [0]

    def observer(tick: int, frame: Any, command: np.ndarray, truth: Any) -> None:
        step = ctl.last_step
        if step is not None and step.applied:
            applied[0] += 1
        if job.record_sensors and step is not None and step.phase >= 0:
            # The smoothed sensors: what the anomaly gate and the selection rule compare.
            rows.append((step.phase, np.array(step.sensors, dtype=float)))

    t0 = time.perf_counter()
    res = run_episode(ctl, seed=job.seed, uncertainty=job.world, max_seconds=job.max_seconds,
                      initial_posture_rad=posture, observer=observer, observe_truth=False)
    out = {"key": job.key, "seed": res.seed, "distance_m": res.distance_m, "fell": res.fell,
           "time_s": res.time_s, "capped": (not res.fell) and res.time_s >= job.max_seconds - 1e-6,
           "applied_ticks": applied[0], "wall_s": time.perf_counter() - t0, "cost_s": res.cost_s}
    if job.record_sensors:
        keep = len(rows) - (DROP_BEFORE_FALL_TICKS if res.fell else 0)
        rows = rows[: max(0, keep)]
        out["phases"] = np.array([r[0] for r in rows], dtype=np.int64)
        out["sensors"] = np.array([r[1] for r in rows], dtype=float).reshape(-1, SENSOR_COLUMNS)
    return out


@cacheable(*WALK_CODE)
def run_teaching_job(job: TeachingJob) -> dict[str, Any]:
    """Run one :class:`TeachingJob`: the session's summary, its log and where its wall time went."""
    from dataclasses import replace

    from tools.experiments.teaching_episode import run_teaching_session
    from teleop.teachers.walk_teacher import WalkTeacherConfig

    cfg = replace(WalkTeacherConfig(), space=job.space, **job.teacher)
    res = run_teaching_session(job.cycle, seed=job.seed, config=cfg, max_seconds=job.max_seconds,
                               uncertainty=job.world)
    return {"key": job.key, "summary": res.summary(), "log": res.log, "cost_s": res.cost_s}


# Which accelerometer axis each joint-space signal is fitted on (indices into <AccX, AccY>). The
# thesis's fig. 4.14 pairs AccX with roll and AccY with pitch; on the simulated Nao (NAOqi axes:
# x forward, y left) the roll corrections follow AccY and the pitch corrections AccX, so the
# single-sensor association uses the axis that carries the tilt the teacher answered.
NF_INPUT_FOR_OUTPUT: tuple[int, int, int, int] = (1, 0, 1, 0)
# What each case's policy is fitted with, as its file names it: normal fits per bin ("nf", joint
# space) or LWR ("lwr", task space).
FIT_KIND: dict[str, str] = {"c": "nf", "e": "lwr", "f": "lwr"}


def fit_nf_case_c(acc_counts: np.ndarray, corrections_rad: np.ndarray):
    """Case (c): 256-bin normal fits, C_roll_{L,R} on AccY counts, C_pitch_{L,R} on AccX counts."""
    from robot_side.mc.generalisers import NormalFitPerBin
    from robot_side.walk.joint_space import SIGNAL_NAMES
    from robot_side.walk.policies import NF_STATE

    return NormalFitPerBin.fit(acc_counts, corrections_rad, state_names=NF_STATE, action_names=SIGNAL_NAMES,
                               input_for_output=NF_INPUT_FOR_OUTPUT, bin_low=-128, bin_high=127,
                               min_points=3, empty="nearest")


def fit_case_policy(case: str, demo: Any, cycle_length: int, lwr_bandwidth: float) -> Any:
    """Case ``case``'s correction policy from its selected demonstrations: (c) the normal fits,
    (e) and (f) the LWR of kernel width ``lwr_bandwidth``."""
    from robot_side.walk.policies import NF_STATE, fit_lwr, walk_state_matrix

    if case not in FIT_KIND:
        raise ValueError(f"case {case!r} has no fitted policy (one of {sorted(FIT_KIND)})")
    counts = walk_state_matrix(NF_STATE, demo.phase, demo.sensors_smoothed)
    if case == "c":
        return fit_nf_case_c(counts, demo.received)
    return fit_lwr(demo.phase, counts, demo.received, cycle_length=cycle_length, bandwidth=lwr_bandwidth)


@dataclass(frozen=True)
class FitJob:
    """One case's policy fit.

    Attributes:
        key: ``"<robot>:fit <case>"``, how the driver finds the result again.
        case: ``"c"``, ``"e"`` or ``"f"`` (:data:`FIT_KIND`).
        demo: the selected demonstrations (a :class:`tools.logs.walk_log.WalkSessionLog`).
        cycle_length: the walk cycle's number of phases.
        lwr_bandwidth: the LWR's kernel width (cases e and f).
    """

    key: str
    case: str
    demo: Any
    cycle_length: int
    lwr_bandwidth: float = 1.0


@cacheable(*WALK_CODE)
def run_fit_job(job: FitJob) -> dict[str, Any]:
    """Fit one :class:`FitJob`: the policy and how many points it was fitted from."""
    return {"key": job.key, "policy": fit_case_policy(job.case, job.demo, job.cycle_length, job.lwr_bandwidth),
            "points": len(job.demo)}
