"""``mrmc experiment world``: does the simulated world fail the way the thesis's Nao did? (open loop only)

    mrmc experiment world --seeds 16 --robots 1 --out runs/world --workers 2 --json

The calibration checks of the walking world, all on case (a), the shipped cycle (or ``--cycle``)
played open loop, never on a corrected case, at least 3 robots x 16 seeds; per robot and pooled.
Thresholds are fixed here, in advance. A failure that builds up backwards over ~10 cycles is the
thesis's kind of failure ("starts losing its balance after around the 200th timestep", fig. 4.6 b;
it corrects hip roll and pitch, foot x and y):

- gradual, in the plane of the fall: the per-cycle peak torso tilt in that plane (pitch for a
  backward or forward fall, roll for a sideways one; |tilt - its median over the walk's first 5
  cycles|) grows over the last 3 complete cycles (each at least the one before, the last at least
  1.25 x the one 3 cycles earlier) before >= 75 % of the falls;
- distances, per robot: mean 1-4 m, coefficient of variation 0.3-0.5, max/mean 1.3-2.0, none under
  0.3 m, at most one at the cap, none ending behind its start; the black-box walk engine falls at a
  comparable distance (its mean within 0.5-2 x the open loop's);
- visible: the K = 3 anomaly gate on the band of the band walks (median and 1.4826 MAD per phase of
  the smoothed AccX/AccY over their first 10 s) opens at least once between 10 s and 2 s before
  >= 75 % of the falls, and on at most 10 % of the ticks of the first 10 s (the start transient).
  The band walks (``--band``) are ``warm-matched`` (default: the same world, each band walk's
  starting warmth, battery and carpet drawn as the checked walks' are, on seeds of their own: the
  start state the walk experiment's own band sees) or ``cold`` (no initial warmth);
- correctable, in both spaces (``--correctable``): the scripted teacher beats the walk it corrects,
  paired by seed, one-sided Wilcoxon p < 0.05: joint space on the shipped cycle against (a), task
  space on the advice-improved cycle (the walk experiment's advice search, on training seeds)
  against (d); a teacher that does not help cannot be learned from;
- predictable (reported, no threshold): the cross-validated R^2 (one linear model per eighth of the
  cycle, folds by session) of the teacher's task-space corrections on <t, AccX, AccY> and on the
  torso angles <t, AngleX, AngleY>;
- reported, no threshold: the previous calibration's roll-amplitude and AccX/AccY |z| growth;
- smoothness (reported, no threshold): Spearman's rho of distance against the initial warmth, the
  battery factor and the carpet stiffness drawn per episode;
- fall directions (reported, no threshold): each fall as sideways (the torso's roll at the fall is
  the larger tilt), backwards or forwards (its pitch), since a gradual failure in the thesis's
  sense is a sway in the frontal plane;
- late sway (reported, no threshold): each walk's median per-cycle roll amplitude over its last
  5 cycles (median and max over the walks), and how many walks end behind their start: a walk
  that rocks in place to the cap, which the falls do not show.

``--sweep FIELD=V1,V2,...`` runs these checks once per value of one world number and maps how
the walks end (``tools/experiments/world_sweep.py``); ``--cycle FILE`` plays another cycle than the shipped one
(e.g. one ``mrmc walk capture`` made on the checked robot).

Outputs in ``--out``: ``world_checks.png`` (distances, per-cycle tilt in the plane of the fall and |z| before each fall,
distance against the draws) and ``world_checks.json``; the table on stderr (stdout without --json).
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.walk.cycle import CycleFileError, cycle_path_argument
from sim_bridge.walk_uncertainty import UncertaintyConfig, resolve_uncertainty
from tools.experiments import world_sweep
from tools.jobs import JobRunner, add_runner_arguments, run_command
from tools.report import print_report

log = logging.getLogger("experiment.world")

K_SIGMA = 3.0
GROWTH_CYCLES = 3
GROWTH_FACTOR = 1.25
PASS_FRACTION = 0.75
COLD_SECONDS = 10.0
GATE_LEAD_S = (2.0, 10.0)
# Reported, no threshold: a walk's late sway is the median per-cycle roll amplitude of its last cycles.
LATE_SWAY_CYCLES = 5
FIRST_SECONDS_OPEN_MAX = 0.10
DISTANCE_MEAN_M = (1.0, 4.0)
DISTANCE_CV = (0.3, 0.5)
MAX_OVER_MEAN = (1.3, 2.0)
# The tilt's baseline: the walk's first cycles.
BASELINE_CYCLES = 5
MIN_DISTANCE_M = 0.3
MAX_CAPPED = 1
ENGINE_RATIO = (0.5, 2.0)
ACC_COLUMNS = (0, 1)  # AccX, AccY in MODEL_SENSOR_NAMES order
ANGLE_COLUMNS = (5, 6)  # AngleX, AngleY
PHASE_BINS = 8
# The teacher beats the walk it corrects, paired one-sided Wilcoxon below this.
CORRECTABLE_P = 0.05
# Which walks the gate's band is estimated from (see the module docstring).
BAND_SOURCES = ("cold", "warm-matched")


@dataclass(frozen=True)
class TeachingJob:
    """One session of the unchanged scripted teacher (joint or task space) on a cycle."""

    key: str
    seed: int
    world: UncertaintyConfig
    max_seconds: float
    cycle_path: str = ""  # "": the shipped cycle
    space: str = "task"


def _cycle(path: str) -> Any:
    from robot_side.walk.cycle import default_cycle_path, load_cycle

    return load_cycle(path or default_cycle_path())


def teaching_job(job: TeachingJob) -> dict[str, Any]:
    from dataclasses import replace as _replace

    from teleop.teachers.walk_teacher import WalkTeacherConfig
    from tools.experiments.teaching_episode import run_teaching_session

    cycle = _cycle(job.cycle_path)
    res = run_teaching_session(cycle, seed=job.seed,
                               config=_replace(WalkTeacherConfig(), space=job.space), max_seconds=job.max_seconds,
                               uncertainty=job.world)
    lg = res.log
    has = lg.has_correction & (lg.phase >= 0)
    return {"key": job.key, "seed": job.seed, "phase": lg.phase[has], "sensors": lg.sensors_smoothed[has],
            "received": lg.received[has], "cycle_length": cycle.length, "distance_m": res.distance_m}


def cross_validated_r2(sessions: list[dict[str, Any]], columns: tuple[int, ...]) -> float:
    """R^2 of the corrections, predicted per phase bin by a linear model on ``columns``, one fold per session."""
    if len(sessions) < 2:
        return float("nan")
    residual = total = 0.0
    for k, held in enumerate(sessions):
        train = [s for i, s in enumerate(sessions) if i != k]
        length = held["cycle_length"]
        phase_tr = np.concatenate([s["phase"] for s in train])
        x_tr = np.concatenate([s["sensors"][:, columns] for s in train])
        y_tr = np.concatenate([s["received"] for s in train])
        bins_tr = (phase_tr * PHASE_BINS) // length
        bins_te = (held["phase"] * PHASE_BINS) // length
        pred = np.zeros_like(held["received"])
        for b in range(PHASE_BINS):
            tr, te = bins_tr == b, bins_te == b
            if not te.any():
                continue
            if tr.sum() < len(columns) + 2:
                pred[te] = y_tr.mean(axis=0)
                continue
            design = np.column_stack([x_tr[tr], np.ones(int(tr.sum()))])
            coef, *_ = np.linalg.lstsq(design, y_tr[tr], rcond=None)
            pred[te] = np.column_stack([held["sensors"][te][:, columns], np.ones(int(te.sum()))]) @ coef
        residual += float(np.sum((held["received"] - pred) ** 2))
        total += float(np.sum((held["received"] - y_tr.mean(axis=0)) ** 2))
    return 1.0 - residual / total if total > 0 else float("nan")


@dataclass(frozen=True)
class WalkJob:
    """One open-loop (or engine) walk of the checks."""

    key: str
    seed: int
    world: UncertaintyConfig
    max_seconds: float
    controller: str = "openloop"  # or "engine"
    cycle_path: str = ""  # "": the shipped cycle


def walk_job(job: WalkJob) -> dict[str, Any]:
    """Walk, recording per tick the phase, smoothed AccX/AccY and the true torso roll and pitch."""
    from robot_side.walk.smoothing import RunningMean
    from sim_bridge.episodes import make_controller, run_episode

    cycle = _cycle(job.cycle_path)
    ctl = make_controller(job.controller, cycle=cycle)
    smooth = RunningMean(2, window=5)
    rows: list[tuple[float, float, float, float]] = []

    def observer(tick: int, frame: Any, command: np.ndarray, truth: Any) -> None:
        acc = smooth.update(np.asarray(frame.accelerometer_mps2[:2], dtype=float))
        rows.append((float(acc[0]), float(acc[1]), float(truth.base_rpy_rad[0]), float(truth.base_rpy_rad[1])))

    captured: dict[str, Any] = {}

    def grab(endpoint: Any) -> None:
        captured.update(warmth_k=endpoint.servo_episode.initial_warmth_k,
                        battery=endpoint.servo_episode.battery_factor,
                        carpet_npm=endpoint.servo_episode.carpet_stiffness_npm)

    t0 = time.perf_counter()
    res = run_episode(ctl, seed=job.seed, uncertainty=job.world, max_seconds=job.max_seconds, observer=observer)
    from sim_bridge.sim_endpoint import SimNaoEndpoint

    with SimNaoEndpoint(seed=job.seed, uncertainty=job.world) as ep:  # the draws of this episode
        grab(ep)
    a = np.array(rows, dtype=float).reshape(-1, 4)
    return {"key": job.key, "seed": job.seed, "distance_m": res.distance_m, "fell": res.fell, "time_s": res.time_s,
            "capped": (not res.fell) and res.time_s >= job.max_seconds - 1e-6, "acc": a[:, :2], "roll": a[:, 2], "pitch": a[:, 3],
            "cycle_length": cycle.length, "blend_ticks": 50, "wall_s": time.perf_counter() - t0, **captured}


def phase_of(n_ticks: int, cycle_length: int, blend_ticks: int) -> np.ndarray:
    """The cycle phase of each tick of an open-loop walk (-1 during the start blend)."""
    t = np.arange(n_ticks) - blend_ticks
    return np.where(t < 0, -1, np.mod(t, cycle_length))


def cold_band(walks: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """Median and 1.4826 MAD per phase of the smoothed AccX/AccY of cold walks."""
    length = walks[0]["cycle_length"]
    mu, sd = np.zeros((length, 2)), np.ones((length, 2))
    phases = np.concatenate([phase_of(len(w["acc"]), length, w["blend_ticks"]) for w in walks])
    acc = np.concatenate([w["acc"] for w in walks])
    for t in range(length):
        pick = acc[phases == t]
        if len(pick) >= 3:
            med = np.median(pick, axis=0)
            mu[t], sd[t] = med, np.maximum(1.4826 * np.median(np.abs(pick - med), axis=0), 1e-3)
    return mu, sd


def fall_direction(roll_rad: float, pitch_rad: float) -> str:
    """Which way the torso went down, from its tilt at the fall: ``sideways`` where the roll is the
    larger, else ``backwards`` (pitch < 0: the torso tips back, measured against the walk's travel)
    or ``forwards``."""
    if abs(roll_rad) >= abs(pitch_rad):
        return "sideways"
    return "backwards" if pitch_rad < 0 else "forwards"


def grows(values: np.ndarray) -> bool:
    """The last ``GROWTH_CYCLES`` values each at least the one before, the last >= factor x the first."""
    if len(values) < GROWTH_CYCLES + 1:
        return False
    tail = values[-(GROWTH_CYCLES + 1):]
    return bool(np.all(np.diff(tail) >= 0.0) and tail[-1] >= GROWTH_FACTOR * tail[0])


def per_cycle(values: np.ndarray, phases: np.ndarray, reduce: Any) -> np.ndarray:
    """One value per complete cycle (phase 0 to the end) of ``values``."""
    starts = np.flatnonzero(phases == 0)
    return np.array([reduce(values[a:b]) for a, b in zip(starts[:-1], starts[1:])])


def plane_tilt_per_cycle(tilt_rad: np.ndarray, phases: np.ndarray) -> np.ndarray:
    """Per complete cycle, the peak |tilt - baseline|, the baseline the median tilt over the walk's
    first ``BASELINE_CYCLES`` cycles (the tilt in the plane of the fall: pitch or roll)."""
    starts = np.flatnonzero(phases == 0)
    if len(starts) < 2:
        return np.zeros(0)
    end = starts[min(BASELINE_CYCLES, len(starts) - 1)]
    base = float(np.median(tilt_rad[starts[0]:end]))
    return per_cycle(np.abs(np.asarray(tilt_rad, dtype=float) - base), phases, np.max)


def analyse_walk(w: dict[str, Any], mu: np.ndarray, sd: np.ndarray, period_s: float = 0.02) -> dict[str, Any]:
    phases = phase_of(len(w["acc"]), w["cycle_length"], w["blend_ticks"])
    valid = phases >= 0
    z = np.zeros(len(phases))
    z[valid] = np.max(np.abs((w["acc"][valid] - mu[phases[valid]]) / sd[phases[valid]]), axis=1)
    open_ = z > K_SIGMA
    roll_amp = per_cycle(w["roll"], phases, np.ptp)
    z_mean = per_cycle(z, phases, np.mean)
    direction = fall_direction(float(w["roll"][-1]), float(w["pitch"][-1])) if w["fell"] else None
    first = int(round(COLD_SECONDS / period_s))
    late = roll_amp[-LATE_SWAY_CYCLES:]
    tilt = plane_tilt_per_cycle(w["roll"] if direction == "sideways" else w["pitch"], phases)
    out = {"roll_amplitude_per_cycle": roll_amp.tolist(), "z_per_cycle": z_mean.tolist(),
           "plane_tilt_per_cycle": tilt.tolist(), "distance_m": float(w["distance_m"]),
           "late_sway_rad": float(np.median(late)) if len(late) else float("nan"),
           "first_10s_open": int(open_[:first][valid[:first]].sum()), "first_10s_ticks": int(valid[:first].sum())}
    if w["fell"]:
        n = len(phases)
        lo = max(0, n - int(round(GATE_LEAD_S[1] / period_s)))
        hi = max(0, n - int(round(GATE_LEAD_S[0] / period_s)))
        opened = np.flatnonzero(open_[lo:hi])
        out.update(gradual=grows(tilt), roll_growth=grows(roll_amp), z_growth=grows(z_mean),
                   gate_early=bool(len(opened)), fall_direction=direction,
                   gate_lead_s=float((n - (lo + opened[0])) * period_s) if len(opened) else 0.0)
    return out


def checks(walks: list[dict[str, Any]], engine: list[dict[str, Any]], cold: list[dict[str, Any]],
           max_seconds: float) -> dict[str, Any]:
    """Every check's figure and verdict."""
    from scipy import stats

    mu, sd = cold_band(cold)
    per = [analyse_walk(w, mu, sd) for w in walks]
    d = np.array([w["distance_m"] for w in walks])
    falls = [p for p, w in zip(per, walks) if w["fell"]]

    def share(key: str) -> float:
        return float(np.mean([p[key] for p in falls])) if falls else 0.0

    mean = float(d.mean())
    cv = float(d.std(ddof=1) / mean) if len(d) > 1 and mean > 0 else float("nan")
    engine_mean = float(np.mean([w["distance_m"] for w in engine])) if engine else float("nan")
    open_ticks = sum(p["first_10s_open"] for p in per)
    first_ticks = max(1, sum(p["first_10s_ticks"] for p in per))
    d_min = float(d.min())
    result: dict[str, Any] = {
        "gradual_fraction": {"value": share("gradual"), "pass": share("gradual") >= PASS_FRACTION},
        "distance_mean_m": {"value": mean, "pass": DISTANCE_MEAN_M[0] <= mean <= DISTANCE_MEAN_M[1]},
        "distance_cv": {"value": cv, "pass": bool(DISTANCE_CV[0] <= cv <= DISTANCE_CV[1])},
        "max_over_mean": {"value": float(d.max() / mean) if mean > 0 else float("nan"),
                          "pass": bool(mean > 0 and MAX_OVER_MEAN[0] <= d.max() / mean <= MAX_OVER_MEAN[1])},
        "min_distance_m": {"value": d_min, "pass": bool(d_min >= MIN_DISTANCE_M)},
        "capped_runs": {"value": int(sum(w["capped"] for w in walks)),
                        "pass": int(sum(w["capped"] for w in walks)) <= MAX_CAPPED},
        "behind_start": {"value": int(np.sum(d < 0.0)), "pass": bool(np.sum(d < 0.0) == 0)},
        "engine_over_open_loop": {"value": engine_mean / mean if mean > 0 else float("nan"),
                                  "pass": bool(mean > 0 and ENGINE_RATIO[0] <= engine_mean / mean <= ENGINE_RATIO[1])},
        "gate_early_fraction": {"value": share("gate_early"), "pass": share("gate_early") >= PASS_FRACTION},
        "gate_open_first_10s": {"value": open_ticks / first_ticks,
                                "pass": open_ticks / first_ticks <= FIRST_SECONDS_OPEN_MAX},
        # Reported, no threshold (the checks of the previous calibration).
        "roll_growth_fraction": {"value": share("roll_growth"), "pass": None},
        "z_growth_fraction": {"value": share("z_growth"), "pass": None},
    }
    smooth = {}
    for key in ("warmth_k", "battery", "carpet_npm"):
        x = np.array([w[key] for w in walks])
        rho = stats.spearmanr(x, d) if np.ptp(x) > 0 else None
        smooth[key] = {"rho": float(rho.statistic) if rho else float("nan"),
                       "p": float(rho.pvalue) if rho else float("nan")}
    result["smoothness_spearman"] = smooth
    # Reported, no threshold: the thesis's falls build up in the frontal plane (a sway it cannot hold).
    result["fall_directions"] = {d: sum(p["fall_direction"] == d for p in falls)
                                 for d in ("sideways", "backwards", "forwards")}
    # Reported, no threshold: how large the sway is late in each walk (a walk that rocks without
    # falling shows here, not in the falls), and how many walks end behind where they started.
    sway = np.array([p["late_sway_rad"] for p in per], dtype=float)
    sway = sway[np.isfinite(sway)]
    result["late_sway"] = {"median_rad": float(np.median(sway)) if len(sway) else float("nan"),
                           "max_rad": float(sway.max()) if len(sway) else float("nan"),
                           "walked_backwards": int(np.sum(d < 0.0))}
    return {"checks": result, "per_walk": per, "falls": len(falls), "walks": len(walks),
            "distances_m": d.tolist(), "engine_distances_m": [w["distance_m"] for w in engine],
            "cap_s": max_seconds, "band": {"mean": mu.tolist(), "std": sd.tolist()}}


def table_text(report: dict[str, Any]) -> str:
    lines = [f"world checks on the open loop (case a): {report['walks']} walks, {report['falls']} falls"
             + (f", gate band from {report['band_walks']} walks" if "band_walks" in report else "")
             + (f", cycle {report['cycle']['path']}" if "cycle" in report else "")]
    for name, c in report["checks"].items():
        if name in ("smoothness_spearman", "fall_directions", "late_sway"):
            continue
        verdict = "reported" if c["pass"] is None else ("PASS" if c["pass"] else "FAIL")
        lines.append(f"  {name:<24} {c['value']:8.3f}   {verdict}")
    for key, s in report["checks"]["smoothness_spearman"].items():
        lines.append(f"  distance vs {key:<12} Spearman rho {s['rho']:+.2f} (p {s['p']:.3f})   reported")
    lines.append("  falls by direction       " + ", ".join(f"{d} {n}" for d, n in
                                                          report["checks"]["fall_directions"].items()) + "   reported")
    sway = report["checks"]["late_sway"]
    lines.append(f"  late sway (roll p-p, last {LATE_SWAY_CYCLES} cycles) median {sway['median_rad']:.3f} rad, max "
                 f"{sway['max_rad']:.3f}; {sway['walked_backwards']} walks end behind their start   reported")
    return "\n".join(lines)


def plot(report: dict[str, Any], walks: list[dict[str, Any]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    ax = axes[0, 0]
    ax.hist(report["distances_m"], bins=12, alpha=0.7, label="open loop")
    if report["engine_distances_m"]:
        ax.hist(report["engine_distances_m"], bins=12, alpha=0.5, label="engine (black box)")
    ax.set_xlabel("distance before falling (m)")
    ax.legend()
    ax.set_title("distances")
    for key, ax, label in (("plane_tilt_per_cycle", axes[0, 1], "peak tilt in the plane of the fall per cycle (rad)"),
                           ("z_per_cycle", axes[1, 0], "mean |z| of smoothed AccX/AccY per cycle")):
        for p, w in zip(report["per_walk"], walks):
            v = np.asarray(p[key])
            if w["fell"] and len(v):
                ax.plot(np.arange(-len(v), 0), v, alpha=0.6)
        ax.set_xlabel("cycles before the fall")
        ax.set_ylabel(label)
    ax = axes[1, 1]
    d = np.array(report["distances_m"])
    for key, marker in (("warmth_k", "o"), ("battery", "s"), ("carpet_npm", "^")):
        x = np.array([w[key] for w in walks], dtype=float)
        if np.ptp(x) > 0:
            ax.scatter((x - x.min()) / np.ptp(x), d, marker=marker, label=key)
    ax.set_xlabel("draw, scaled to [0, 1]")
    ax.set_ylabel("distance (m)")
    ax.legend()
    fig.suptitle("mrmc experiment world: calibration checks on the open loop", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def band_jobs(world: UncertaintyConfig, band: str, *, robots: list[int], first_seed: int,
              per_robot: int, cycle_path: str = "") -> list[WalkJob]:
    """The walks the gate's band is estimated from: ``cold`` (no initial warmth) or ``warm-matched``
    (the checked world itself, warmth drawn per episode as in the checked walks), first 10 s each,
    on seeds of their own (first_seed + 5000 ..)."""
    if band not in BAND_SOURCES:
        raise ValueError(f"band {band!r}: one of {', '.join(BAND_SOURCES)}")
    band_world = world if band == "warm-matched" else replace(world, initial_warmth_max_k=0.0)
    return [WalkJob(f"{band}:{r}:{first_seed + 5000 + s}", first_seed + 5000 + s, replace(band_world, robot_seed=r),
                    COLD_SECONDS, cycle_path=cycle_path) for r in robots for s in range(per_robot)]


def correctable(runner: JobRunner, *, world: UncertaintyConfig, robots: list[int], seeds: list[int],
                max_seconds: float, walks: list[dict[str, Any]], out: Path, advice_seeds: int = 6,
                advice_seconds: float = 40.0, first_seed: int = 0) -> dict[int, dict[str, Any]]:
    """Per robot, the scripted teacher against the walk it corrects, paired by seed: joint space on
    the shipped cycle against (a) (``walks``), task space on the advice-improved cycle (the walk
    experiment's own advice search, training seeds) against (d); and the predictability R^2."""
    from robot_side.walk.cycle import default_cycle_path
    from tools.experiments import significance
    from tools.experiments.walk import ExperimentConfig, advice_search

    result: dict[int, dict[str, Any]] = {}
    for r in robots:
        w = replace(world, robot_seed=r)
        cfg = ExperimentConfig(seed=first_seed, advice_seeds=advice_seeds, advice_seconds=advice_seconds)
        (out / f"robot_{r}").mkdir(parents=True, exist_ok=True)
        improved, advice = advice_search(runner, default_cycle_path(), cfg, out / f"robot_{r}", w)
        d_walks = runner.map(walk_job, [WalkJob(f"d:{r}:{s}", s, w, max_seconds, cycle_path=str(improved))
                                        for s in seeds], f"(d) robot {r}")
        teach = [TeachingJob(f"{space}:{r}:{s}", s, w, max_seconds, path, space)
                 for space, path in (("joint", ""), ("task", str(improved))) for s in seeds]
        sessions = runner.map(teaching_job, teach, f"teacher {r}")
        a = {x["seed"]: x["distance_m"] for x in walks if x["key"].split(":")[1] == str(r)}
        d = {x["seed"]: x["distance_m"] for x in d_walks}
        joint = {x["seed"]: x["distance_m"] for x in sessions if x["key"].startswith("joint")}
        task = [x for x in sessions if x["key"].startswith("task")]
        tj = significance.paired_greater(joint, a)
        tt = significance.paired_greater({x["seed"]: x["distance_m"] for x in task}, d)
        usable = [x for x in task if len(x["phase"])]
        result[r] = {
            "teacher_joint_over_a": {"value": tj["mean_difference_m"], "p": tj["p"],
                                     "pass": bool(tj["p"] < CORRECTABLE_P)},
            "teacher_task_over_d": {"value": tt["mean_difference_m"], "p": tt["p"],
                                    "pass": bool(tt["p"] < CORRECTABLE_P)},
            "r2_acc": {"value": cross_validated_r2(usable, ACC_COLUMNS), "pass": None},
            "r2_angle": {"value": cross_validated_r2(usable, ANGLE_COLUMNS), "pass": None},
            "advice": advice["chosen"], "d_mean_m": float(np.mean(list(d.values()))) if d else float("nan"),
        }
    return result


# The checks that decide (the rest are reported); per robot.
DECIDING_CHECKS: tuple[str, ...] = (
    "gradual_fraction", "distance_mean_m", "distance_cv", "max_over_mean", "min_distance_m", "capped_runs",
    "behind_start", "engine_over_open_loop", "gate_early_fraction", "gate_open_first_10s",
    "teacher_joint_over_a", "teacher_task_over_d")


def passes(per_robot: dict[Any, dict[str, Any]]) -> int:
    """How many (check, robot) pairs of the deciding checks pass: the stopping rule's count."""
    return int(sum(bool(c[k]["pass"]) for c in per_robot.values() for k in DECIDING_CHECKS if k in c))


def run_checks(runner: JobRunner, *, world: UncertaintyConfig, seeds: int, first_seed: int, robots: list[int],
               max_seconds: float, engine_seeds: int, cold_seeds: int, out: Path,
               teacher_sessions: int = 0, band: str = "warm-matched", cycle_path: str = "",
               correct: bool = False, advice_seeds: int = 6, advice_seconds: float = 40.0) -> dict[str, Any]:
    """Every check, per robot and pooled; with ``correct`` the teacher's checks (and R^2) too."""
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    jobs = [WalkJob(f"a:{r}:{first_seed + s}", first_seed + s, replace(world, robot_seed=r), max_seconds,
                    cycle_path=cycle_path) for r in robots for s in range(seeds)]
    cold = band_jobs(world, band, robots=robots, first_seed=first_seed, per_robot=cold_seeds, cycle_path=cycle_path)
    eng = [WalkJob(f"engine:{r}:{first_seed + s}", first_seed + s, replace(world, robot_seed=r), max_seconds,
                   "engine") for r in robots for s in range(engine_seeds)]
    cold_walks = runner.map(walk_job, cold, f"{band} band walks")
    walks = runner.map(walk_job, jobs, "open loop")
    engine = runner.map(walk_job, eng, "engine") if eng else []
    report = checks(walks, engine, cold_walks, max_seconds)

    def of(rows: list[dict[str, Any]], r: int) -> list[dict[str, Any]]:
        return [x for x in rows if x["key"].split(":")[1] == str(r)]

    per_robot: dict[int, dict[str, Any]] = {r: checks(of(walks, r), of(engine, r), of(cold_walks, r),
                                                      max_seconds)["checks"] for r in robots}
    if correct:
        extra = correctable(runner, world=world, robots=robots, seeds=[first_seed + s for s in range(seeds)],
                            max_seconds=max_seconds, walks=walks, out=out, first_seed=first_seed,
                            advice_seeds=advice_seeds, advice_seconds=advice_seconds)
        for r in robots:
            per_robot[r].update({k: v for k, v in extra[r].items() if isinstance(v, dict)})
            per_robot[r]["advice"] = extra[r]["advice"]
    if teacher_sessions:
        teach = [TeachingJob(f"teach:{r}:{first_seed + 30000 + s}", first_seed + 30000 + s,
                             replace(world, robot_seed=r), max_seconds, cycle_path)
                 for r in robots for s in range(teacher_sessions)]
        sessions = [t for t in runner.map(teaching_job, teach, "teacher") if len(t["phase"])]
        report["checks"]["r2_acc"] = {"value": cross_validated_r2(sessions, ACC_COLUMNS), "pass": None}
        report["checks"]["r2_angle"] = {"value": cross_validated_r2(sessions, ANGLE_COLUMNS), "pass": None}
    report["per_robot"] = {str(r): c for r, c in per_robot.items()}
    report["passes"] = passes(per_robot)
    report["mean_cv"] = float(np.mean([c["distance_cv"]["value"] for c in per_robot.values()]))
    report["plot"] = str(plot(report, walks, out / "world_checks.png"))
    report["world"] = world.to_dict()
    cycle = _cycle(cycle_path)
    report["cycle"] = {"path": cycle_path or "default", "made_by": cycle.provenance.get("command", "")}
    report["band_walks"] = band
    report["robots"] = robots
    report["wall_s"] = time.monotonic() - t0
    report["walk_wall_s_median"] = float(np.median([w["wall_s"] for w in walks]))
    (out / "world_checks.json").write_text(json.dumps(report, indent=1))
    return report


def calibration_table(report: dict[str, Any]) -> str:
    """Pass/fail per deciding check (rows) and robot (columns), and the stopping rule's count."""
    robots = list(report["per_robot"])
    lines = [f"{'check':<24}" + "".join(f"  robot {r:<10}" for r in robots)]
    for k in (*DECIDING_CHECKS, "r2_acc", "r2_angle"):
        cells = []
        for r in robots:
            c = report["per_robot"][r].get(k)
            if c is None:
                cells.append(f"  {'-':<16}")
                continue
            verdict = "" if c["pass"] is None else (" PASS" if c["pass"] else " FAIL")
            cells.append(f"  {c['value']:7.3f}{verdict:<9}")
        lines.append(f"{k:<24}" + "".join(cells))
    lines.append(f"passes (check x robot): {report['passes']}; mean CV {report['mean_cv']:.3f}")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "Calibration checks of the walking world on the open loop (case a)."
    parser.add_argument("--seeds", type=int, default=16, help="open-loop walks per robot (default 16)")
    parser.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    parser.add_argument("--robots", default="1", help="robot seeds, comma-separated (default 1)")
    parser.add_argument("--uncertainty", default="servo", help="the world: a level name or a JSON table")
    parser.add_argument("--max-seconds", type=float, default=60.0, help="walk cap (default 60)")
    parser.add_argument("--engine-seeds", type=int, default=4, help="engine walks per robot (default 4)")
    parser.add_argument("--cold-seeds", type=int, default=6, help="band walks per robot (default 6)")
    parser.add_argument("--band", choices=BAND_SOURCES, default="warm-matched",
                        help="the gate band's walks: warm-matched (default: the same world's start state, drawn as "
                             "the checked walks', as the walk experiment re-estimates its band) or cold (no initial "
                             "warmth)")
    parser.add_argument("--correctable", action="store_true",
                        help="also the teacher's checks: joint space against (a), task space on the advice-improved "
                             "cycle against (d), paired, with the predictability R^2 (slow: an advice search per robot)")
    parser.add_argument("--teacher-sessions", type=int, default=0,
                        help="task-space teaching sessions per robot for the predictability check (default 0: off)")
    parser.add_argument("--advice-seeds", type=int, default=6,
                        help="training seeds per advice candidate of --correctable's advice search (default 6)")
    parser.add_argument("--advice-seconds", type=float, default=40.0,
                        help="cap of an advice-search walk (default 40)")
    parser.add_argument("--cycle", default="default",
                        help="the walk cycle played open loop: default (the shipped one) or a cycle file "
                             "(e.g. one `mrmc walk capture` made on the checked world)")
    parser.add_argument("--sweep", metavar="FIELD=V1,V2,...",
                        help="run the checks for each value of one world number and map how the walks end "
                             "(e.g. roll_compliance_factor=1,3,5,7,9; see tools/experiments/world_sweep.py)")
    parser.add_argument("--out", default="experiment_world", help="output folder")
    add_runner_arguments(parser, workers_default=2)
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    try:
        world = resolve_uncertainty(json.loads(args.uncertainty) if args.uncertainty.lstrip().startswith("{")
                                    else args.uncertainty)
        robots = [int(x) for x in args.robots.split(",") if x.strip()]
        cycle_path = "" if args.cycle == "default" else str(cycle_path_argument(args.cycle))
        if cycle_path:
            _cycle(cycle_path)  # a missing or damaged file is an error here, not in every job
        sweep = world_sweep.parse_sweep(args.sweep) if args.sweep else None
        if sweep:
            world_sweep.sweep_worlds(world, *sweep)  # every swept world is valid before any walk
    except (ValueError, TypeError, OSError, CycleFileError) as exc:
        log.error("%s", exc)
        return 2
    if args.seeds < 2 or args.cold_seeds < 1 or args.engine_seeds < 0 or args.max_seconds <= 0 or not robots:
        log.error("--seeds >= 2, --cold-seeds >= 1, --engine-seeds >= 0, --max-seconds > 0 and one robot at least")
        return 2
    try:
        runner = JobRunner(workers=args.workers, cluster=args.cluster, max_tasks_per_child=50)
    except ValueError as exc:
        log.error("%s", exc)
        return 2

    def checks_of(r: JobRunner, w: UncertaintyConfig, out: Path) -> dict[str, Any]:
        return run_checks(r, world=w, seeds=args.seeds, first_seed=args.seed, robots=robots,
                          max_seconds=args.max_seconds, engine_seeds=args.engine_seeds, cold_seeds=args.cold_seeds,
                          out=out, teacher_sessions=args.teacher_sessions, band=args.band, cycle_path=cycle_path,
                          correct=args.correctable, advice_seeds=args.advice_seeds,
                          advice_seconds=args.advice_seconds)

    done: list[dict[str, Any]] = []  # a sweep's rows so far

    def run(r: JobRunner) -> dict[str, Any]:
        if sweep:
            return world_sweep.run_sweep(lambda w, out: checks_of(r, w, out), world, *sweep, Path(args.out), done)
        return checks_of(r, world, Path(args.out))

    def partial(stop: Any) -> tuple[str, dict[str, Any]]:
        if not sweep:
            return "interrupted", {}
        so_far = {"sweep": sweep[0], "values": sweep[1], "rows": done}
        return world_sweep.table_text(so_far), so_far

    result = run_command(runner, run, partial, out=Path(args.out), as_json=args.json)
    if isinstance(result, int):
        return result
    if sweep:
        print_report(world_sweep.table_text(result), result, as_json=args.json)
    else:
        print_report(table_text(result) + "\n\n" + calibration_table(result),
                     {k: v for k, v in result.items() if k != "band"}, as_json=args.json)
    if not args.json:
        print(f"plot: {result['plot']}")
    return 0
