"""``mrmc experiment diagnose``: why the learned corrections walk shorter than the walk they correct.

    mrmc experiment diagnose --robots 1 --runs 8 --train-minutes 3 --out runs/diagnose --json

Training and validation seeds only (the evaluation seeds of ``experiment walk`` stay unseen). One
robot at a time is taught and fitted exactly as ``experiment walk`` does (:func:`tools.
experiment_walk.train_robot`), then four views of the pipeline teacher -> demonstrations ->
selection -> fit -> reuse, each a number in ``diagnosis.json`` and a panel of ``diagnosis.png``:

- **on-policy agreement**: cases (c) and (e) walk the validation seeds with the scripted teacher
  watching but not applying (asked every tick what it would do); per signal, on the ticks the
  teacher would intervene, the sign agreement, correlation and R^2 of the policy's correction
  against the teacher's; beside it the same for each teaching session held out of the fit;
- **cause or consequence**: the cross-correlation of each correction signal with the smoothed
  AccX / AccY deviation it is paired with, at lags -1..+1 s (positive lag: the sensor *after* the
  correction). A peak at a positive lag within reach of the pairing means the demonstrations pair
  a correction with its own consequence;
- **the closed loop's sign**: a step test (a constant correction on each hand axis, both hips or
  both feet, on a standing and on a walking robot, against the same seed with none) gives the
  plant's dAcc/dC; the policy's local gain dC/dAcc at the normal walk's state of each phase times
  it is the loop gain; positive is positive feedback (:func:`loop_gain`);
- **the data**: demonstrations per NF bin and per phase, the selection's keep rate against the
  thesis's 25,428 of ~83,000 (31 %), the policies' offsets (their correction on the normal walk)
  against the teacher's mean correction, and how many ticks case (c) holds a sample.

Validation distances of (a), (c), (d), (e), (f) (the same walks) go beside them, so every change
of the pipeline is judged here, on validation seeds, before any evaluation run.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.walk.cycle import MODEL_SENSOR_NAMES, WalkCycle
from sim_bridge.walk_uncertainty import UncertaintyConfig
from tools.experiments.walk_jobs import fit_case_policy
from tools.jobs import JobRunner, run_command
from tools.report import print_report
from tools.result_cache import cache_from_args

log = logging.getLogger("experiment.diagnose")

TICK_S = 0.02
MAX_LAG_TICKS = 50  # +- 1 s
ACC = (0, 1)  # AccX, AccY in MODEL_SENSOR_NAMES order
ACC_NAMES = ("AccX", "AccY")
# Counts of the V2 scale per m/s^2 (128 counts for 2 g).
COUNTS_PER_MPS2 = 128.0 / (2.0 * 9.80665)
# The hand axes: which signals move together (both hips / both feet), per space.
AXES: dict[str, dict[str, tuple[int, int]]] = {"joint": {"roll": (0, 2), "pitch": (1, 3)},
                                               "task": {"x": (0, 2), "y": (1, 3)}}
STEP_SIZE = {"joint": 0.03, "task": 0.006}  # rad, m: about a third of the teacher's full scale
STEP_ONSET_S = 3.0
STEP_WINDOW_S = (0.5, 2.5)  # after the onset
THESIS_KEEP_RATE = 25428 / 83000
CASE_SPACE = {"c": "joint", "e": "task", "f": "task"}


# ---------------------------------------------------------------------------------------------
# Agreement, lags, gains: pure functions of arrays.


def agreement(policy: np.ndarray, teacher: np.ndarray) -> list[dict[str, float]]:
    """Per signal (columns): sign agreement, Pearson r and R^2 of ``policy`` against ``teacher``."""
    p, t = np.atleast_2d(np.asarray(policy, float)), np.atleast_2d(np.asarray(teacher, float))
    ok = np.all(np.isfinite(p), axis=1) & np.all(np.isfinite(t), axis=1)
    p, t = p[ok], t[ok]
    out = []
    for j in range(t.shape[1] if t.ndim == 2 else 0):
        x, y = p[:, j], t[:, j]
        n = len(y)
        sst = float(np.sum((y - y.mean()) ** 2)) if n else 0.0
        r = float(np.corrcoef(x, y)[0, 1]) if n > 2 and np.std(x) > 0 and np.std(y) > 0 else float("nan")
        out.append({"n": int(n), "sign_agreement": float(np.mean(np.sign(x) == np.sign(y))) if n else float("nan"),
                    "r": r, "r2": 1.0 - float(np.sum((y - x) ** 2)) / sst if sst > 0 else float("nan")})
    return out


def lagged_correlation(correction: np.ndarray, sensor: np.ndarray, max_lag: int = MAX_LAG_TICKS) -> np.ndarray:
    """corr(C[t], S[t + L]) for L = -max_lag .. max_lag (L > 0: the sensor after the correction)."""
    c, s = np.asarray(correction, float), np.asarray(sensor, float)
    out = np.full(2 * max_lag + 1, np.nan)
    n = len(c)
    for i, lag in enumerate(range(-max_lag, max_lag + 1)):
        a, b = (c[: n - lag], s[lag:]) if lag >= 0 else (c[-lag:], s[: n + lag])
        if len(a) > 2 and np.std(a) > 0 and np.std(b) > 0:
            out[i] = float(np.corrcoef(a, b)[0, 1])
    return out


def lag_summary(curve: np.ndarray, max_lag: int = MAX_LAG_TICKS) -> dict[str, float]:
    """Where |corr| peaks (s, positive: sensor after the correction), its value, and the value at lag 0."""
    if not np.any(np.isfinite(curve)):
        return {"peak_lag_s": float("nan"), "peak_r": float("nan"), "r_at_0": float("nan")}
    i = int(np.nanargmax(np.abs(curve)))
    return {"peak_lag_s": (i - max_lag) * TICK_S, "peak_r": float(curve[i]), "r_at_0": float(curve[max_lag])}


def loop_gain(policy_gain: np.ndarray, plant_gain: np.ndarray) -> dict[str, Any]:
    """The loop gain of policy dC/dAcc (axes x sensors, per phase) and plant dAcc/dC (sensors x axes).

    Returns per phase the diagonal loop products and the largest real part of the eigenvalues
    of plant @ policy; positive means the policy's correction pushes the sensor further the way
    it already deviates (positive feedback)."""
    k = np.asarray(policy_gain, float)  # (T, A, S)
    p = np.asarray(plant_gain, float)  # (S, A)
    loop = np.einsum("sa,tab->tsb", p, k)  # (T, S, S): dAcc / dAcc around the loop
    eig = np.array([np.max(np.linalg.eigvals(m).real) if np.all(np.isfinite(m)) else np.nan for m in loop])
    return {"loop_max_eig_real": eig.tolist(), "positive_phases": int(np.sum(eig > 0)),
            "phases": int(np.sum(np.isfinite(eig))),
            "loop_diagonal": [np.diag(m).tolist() for m in loop]}


def policy_local_gain(policy: Any, phases: int, mu_acc_mps2: np.ndarray, axes: dict[str, tuple[int, int]],
                      step_counts: float = 2.0) -> np.ndarray:
    """(T, A, 2) dC/dAcc (per m/s^2) of a walk policy at the normal state mu(t) of each phase,
    by a central difference of +- ``step_counts`` V2 counts on AccX and AccY; A the hand axes
    (the mean of the axis's two signals)."""
    from robot_side.walk.policies import WalkStateBuilder

    names = tuple(policy.state_names)
    build = WalkStateBuilder(names)
    out = np.zeros((phases, len(axes), 2))
    for t in range(phases):
        base = np.zeros(len(MODEL_SENSOR_NAMES))
        base[0], base[1] = mu_acc_mps2[t]
        state = build(t, base)
        for s in range(2):
            name = ("AccelerometerX_counts", "AccelerometerY_counts")[s]
            if name not in names:
                continue
            i = names.index(name)
            hi, lo = state.copy(), state.copy()
            hi[i] += step_counts
            lo[i] -= step_counts
            a, b = policy.correction(hi), policy.correction(lo)
            if a is None or b is None:
                continue
            d = (np.asarray(a) - np.asarray(b)) / (2 * step_counts) * COUNTS_PER_MPS2
            for k, (j1, j2) in enumerate(axes.values()):
                out[t, k, s] = 0.5 * (d[j1] + d[j2])
    return out


def policy_offsets(policy: Any, phases: int, mu_acc_mps2: np.ndarray) -> np.ndarray:
    """(T, 4) the policy's correction on the normal walk (the smoothed mu(t) of each phase)."""
    from robot_side.walk.policies import WalkStateBuilder

    build = WalkStateBuilder(policy.state_names)
    out = np.full((phases, len(policy.action_names)), np.nan)
    for t in range(phases):
        base = np.zeros(len(MODEL_SENSOR_NAMES))
        base[0], base[1] = mu_acc_mps2[t]
        a = policy.correction(build(t, base))
        if a is not None:
            out[t] = a
    return out


# ---------------------------------------------------------------------------------------------
# Jobs: a policy walk with the teacher watching, and the step test.


@dataclass(frozen=True)
class WatchedJob:
    """A case walked with its policy while the scripted teacher watches (never applied)."""

    key: str
    seed: int
    cycle: WalkCycle
    world: UncertaintyConfig
    max_seconds: float
    space: str
    policy: Any | None = None
    gate: str | None = None
    every_n_ticks: int = 26
    hold: bool = True
    k_sigma: float = 3.0
    teacher: dict[str, Any] = field(default_factory=dict)


def run_watched_job(job: WatchedJob) -> dict[str, Any]:
    """The walk's distance and, per walking tick, the policy's answer (asked every tick), the
    applied correction and what the teacher would do (its correction and deadman)."""
    from robot_side.walk.controller import DEFAULT_BLEND_TICKS, MCWalkController
    from robot_side.walk.policies import WalkStateBuilder
    from sim_bridge.episodes import engine_stand_pose_rad, run_episode
    from teleop.teachers.walk_teacher import WalkTeacher, WalkTeacherConfig, observation_from_truth

    posture = engine_stand_pose_rad()
    options: dict[str, Any] = {}
    if job.policy is not None:
        options["gate"] = job.gate
        if job.gate == "every_nth":
            options.update(every_n_ticks=job.every_n_ticks, hold=job.hold)
        else:
            # The band the walk experiment's episodes use (EpisodeJob.band).
            options.update(k_sigma=job.k_sigma, band="raw")
    ctl = MCWalkController(job.cycle, job.policy, start_posture_rad=posture, blend_ticks=DEFAULT_BLEND_TICKS,
                           **options)
    teacher = WalkTeacher(replace(WalkTeacherConfig(), space=job.space, seed=int(job.seed), **job.teacher))
    build = WalkStateBuilder(job.policy.state_names) if job.policy is not None else None
    rows: list[tuple] = []
    wish = [np.zeros(4), False]  # the teacher's answer for the coming tick

    def observer(tick: int, frame: Any, command: np.ndarray, truth: Any) -> None:
        step = ctl.last_step
        if step is not None and step.phase >= 0 and step.sensors is not None:
            asked = np.full(4, np.nan)
            if build is not None:
                ans = job.policy.correction(build(step.phase, step.sensors))
                asked = np.full(4, np.nan) if ans is None else np.asarray(ans, float)
            rows.append((step.phase, *step.sensors, *asked, *step.applied_signals, *wish[0], float(wish[1])))
        t_s = (tick + 1) * TICK_S
        out = teacher.step(t_s, observation_from_truth(t_s, truth))
        wish[0], wish[1] = np.asarray(out.corrections, float), bool(out.deadman)

    res = run_episode(ctl, seed=job.seed, uncertainty=job.world, max_seconds=job.max_seconds,
                      initial_posture_rad=posture, observer=observer)
    a = np.array(rows, dtype=float).reshape(-1, 1 + 7 + 4 + 4 + 4 + 1)
    return {"key": job.key, "seed": job.seed, "distance_m": res.distance_m, "fell": res.fell, "time_s": res.time_s,
            "capped": (not res.fell) and res.time_s >= job.max_seconds - 1e-6,
            "applied_ticks": int(np.sum(np.any(a[:, 12:16] != 0, axis=1))), "phase": a[:, 0].astype(np.int64),
            "sensors": a[:, 1:8], "asked": a[:, 8:12], "applied": a[:, 12:16], "teacher": a[:, 16:20],
            "deadman": a[:, 20] > 0.5}


@dataclass(frozen=True)
class StepJob:
    """A constant correction ``value`` on the signals ``signals`` from ``STEP_ONSET_S`` on."""

    key: str
    seed: int
    cycle: WalkCycle
    world: UncertaintyConfig
    space: str
    signals: tuple[int, ...]
    value: float


def run_step_job(job: StepJob) -> dict[str, Any]:
    """Mean smoothed AccX / AccY over the step window (NaN if the robot fell before its end)."""
    from robot_side.walk.controller import DEFAULT_BLEND_TICKS, MCWalkController
    from sim_bridge.episodes import engine_stand_pose_rad, run_episode

    posture = engine_stand_pose_rad()
    ctl = MCWalkController(job.cycle, teacher_space=job.space, start_posture_rad=posture,
                           blend_ticks=DEFAULT_BLEND_TICKS)
    onset = int(round(STEP_ONSET_S / TICK_S))
    corr = np.zeros(4)
    corr[list(job.signals)] = job.value

    class Stepped:
        def command(self, frame: Any, tick: int) -> np.ndarray:
            return ctl.step(frame, corr if (tick >= onset and job.value != 0.0) else None, tick).command

    acc: list[np.ndarray] = []

    def observer(tick: int, frame: Any, command: np.ndarray, truth: Any) -> None:
        acc.append(np.array(ctl.last_step.sensors[:2], dtype=float))

    cap = STEP_ONSET_S + STEP_WINDOW_S[1]
    res = run_episode(Stepped(), seed=job.seed, uncertainty=job.world, max_seconds=cap, initial_posture_rad=posture,
                      observer=observer)
    a = np.array(acc).reshape(-1, 2)
    lo, hi = onset + int(STEP_WINDOW_S[0] / TICK_S), onset + int(STEP_WINDOW_S[1] / TICK_S)
    ok = (not res.fell) and len(a) >= hi
    return {"key": job.key, "acc": a[lo:hi].mean(axis=0).tolist() if ok else [float("nan")] * 2}


def standing_cycle(like: WalkCycle) -> WalkCycle:
    """A 'cycle' that holds the stand pose (the standing robot of the step test)."""
    from sim_bridge.episodes import engine_stand_pose_rad

    pose = np.tile(engine_stand_pose_rad(), (like.length, 1))
    return WalkCycle(pose, np.asarray(like.sensor_mean), np.asarray(like.sensor_std), like.period_s,
                     {"command": "standing (step test)"})


def step_jobs(cycles: dict[str, WalkCycle], world: UncertaintyConfig, seeds: list[int]) -> list[StepJob]:
    """+-step on each hand axis of each space, standing and walking, on each seed."""
    jobs = []
    for space, cycle in cycles.items():
        for posture, cyc in (("standing", standing_cycle(cycle)), ("walking", cycle)):
            for axis, sig in AXES[space].items():
                for sign in (1, -1):
                    for s in seeds:
                        jobs.append(StepJob(f"{space}:{posture}:{axis}:{sign}:{s}", s, cyc, world, space, sig,
                                            sign * STEP_SIZE[space]))
    return jobs


def plant_gains(results: list[dict[str, Any]]) -> dict[str, Any]:
    """dAcc/dC (m/s^2 per rad or per m) per space, posture, axis and sensor: (A(+d) - A(-d)) / 2d,
    the median over the seeds where neither walk fell."""
    by: dict[tuple, dict[int, dict[int, np.ndarray]]] = {}
    for r in results:
        space, posture, axis, sign, seed = r["key"].split(":")
        by.setdefault((space, posture, axis), {}).setdefault(int(seed), {})[int(sign)] = np.asarray(r["acc"])
    out: dict[str, Any] = {}
    for (space, posture, axis), seeds in by.items():
        g = [(v[1] - v[-1]) / (2 * STEP_SIZE[space]) for v in seeds.values() if 1 in v and -1 in v]
        g = [x for x in g if np.all(np.isfinite(x))]
        out.setdefault(space, {}).setdefault(posture, {})[axis] = {
            "dAcc_dC": np.median(g, axis=0).tolist() if g else [float("nan")] * 2, "seeds": len(g)}
    return out


# ---------------------------------------------------------------------------------------------
# The diagnosis of one trained robot.


def sensor_deviation(phase: np.ndarray, sensors: np.ndarray, cycle: WalkCycle) -> np.ndarray:
    """(n, 2) smoothed AccX/AccY minus the cycle's normal mu(t) passed through the same smoother."""
    from robot_side.walk.controller import smoothed_sensor_mean

    mu = smoothed_sensor_mean(cycle)
    return sensors[:, :2] - mu[np.mod(phase, cycle.length)][:, :2]


def lag_structure(logs: list[Any], cycle: WalkCycle) -> dict[str, Any]:
    """Per correction signal and sensor, the lagged correlation over the sessions (mean curve)."""
    curves: dict[str, list[np.ndarray]] = {}
    for lg in logs:
        keep = lg.phase >= 0
        if keep.sum() < 4 * MAX_LAG_TICKS:
            continue
        dev = sensor_deviation(lg.phase[keep], lg.sensors_smoothed[keep], cycle)
        corr = np.nan_to_num(lg.received[keep], nan=0.0)
        for j, name in enumerate(lg.signal_names):
            for s, sname in enumerate(ACC_NAMES):
                curves.setdefault(f"{name}~{sname}", []).append(lagged_correlation(corr[:, j], dev[:, s]))
    out = {}
    for k, cs in curves.items():
        mean = np.nanmean(np.array(cs), axis=0)
        out[k] = {"curve": mean.tolist(), **lag_summary(mean)}
    return out


def held_out_agreement(case: str, logs: list[Any], cycle: WalkCycle, cycle_length: int,
                       lwr_bandwidth: float, select_logs: Any) -> list[dict[str, float]]:
    """Each session held out of the fit in turn; the fit's answer against the held-out
    session's corrections on its intervening ticks, pooled."""
    from robot_side.walk.policies import walk_state_matrix

    preds, truth = [], []
    for k, held in enumerate(logs):
        others = [lg for i, lg in enumerate(logs) if i != k]
        demo = select_logs(others, cycle)
        if demo is None or len(demo) < 10:
            continue
        pol = fit_case_policy(case, demo, cycle_length, lwr_bandwidth)
        m = held.intervening & held.has_correction & (held.phase >= 0)
        if not m.any():
            continue
        states = walk_state_matrix(pol.state_names, held.phase[m], held.sensors_smoothed[m])
        preds.append(pol.correction_batch(states))
        truth.append(held.received[m])
    if not preds:
        return []
    return agreement(np.concatenate(preds), np.concatenate(truth))


def data_summary(trained: Any, cycles: dict[str, WalkCycle], every_n_ticks: int, hold: bool) -> dict[str, Any]:
    """Points per NF bin and per phase, keep rates, offsets, the hold."""
    from robot_side.mc.correction import load_policy
    from robot_side.walk.controller import smoothed_sensor_mean

    out: dict[str, Any] = {"thesis_keep_rate": THESIS_KEEP_RATE,
                           "hold_ticks_case_c": every_n_ticks if hold else 1, "thesis_hold_ticks": 1}
    for space, info in trained.training.items():
        if space == "delay" or not info:
            continue
        out[f"keep_rate_{space}"] = info["selected"] / max(1, info["ticks"])
        out[f"intervening_share_{space}"] = info["intervening_ticks"] / max(1, info["ticks"])
        out[f"ticks_{space}"] = info["ticks"]
        out[f"selected_{space}"] = info["selected"]
    for case, demo in trained.demos.items():
        if demo is None or not trained.policies.get(case):
            continue
        pol = load_policy(trained.policies[case])
        cyc = cycles[CASE_SPACE[case]]
        mu = smoothed_sensor_mean(cyc)[:, :2]
        per_phase = np.bincount(np.mod(demo.phase, cyc.length), minlength=cyc.length)
        offs = policy_offsets(pol, cyc.length, mu)
        rec = {"points": len(demo), "points_per_phase": {"min": int(per_phase.min()),
                                                          "median": float(np.median(per_phase)),
                                                          "max": int(per_phase.max())},
               "offset_on_normal_walk_mean": np.nanmean(offs, axis=0).tolist(),
               "teacher_mean_correction": np.nanmean(demo.received, axis=0).tolist(),
               "teacher_std_correction": np.nanstd(demo.received, axis=0).tolist()}
        if case == "c":
            rec["points_per_bin"] = pol.counts.tolist()
            rec["populated_bins"] = [int(x) for x in pol.populated.sum(axis=1)]
            rec["bin_means"] = pol.means.tolist()
        out[case] = rec
    return out


def diagnose_robot(runner: JobRunner, cfg: Any, robot_seed: int, out: Path, step_seeds: int = 2) -> dict[str, Any]:
    """Train one robot as the walk experiment does, then every view of the module docstring."""
    from robot_side.mc.correction import load_policy
    from robot_side.walk.controller import smoothed_sensor_mean
    from robot_side.walk.cycle import load_cycle
    from tools.experiments import walk as ew
    trained = ew.train_robot(runner, cfg, robot_seed, out)
    specs = trained.case_specs()
    improved = load_cycle(trained.improved_path)
    cycles = {space: cyc for space, cyc in (("joint", trained.shipped), ("task", improved))
              if any(CASE_SPACE[c] == space for c in cfg.cases if c in CASE_SPACE)}
    seeds = ew.evaluation_seeds(replace(cfg, validation=True))
    run = [c for c in ("a", "c", "d", "e", "f") if c in cfg.cases and (c in "ad" or trained.policies.get(c))]
    jobs = []
    for c in run:
        cycle, policy, gate = specs[c]
        space = CASE_SPACE.get(c, "joint" if c == "a" else "task")
        if space not in cycles:
            cycles[space] = cycle
        jobs += [WatchedJob(f"robot{robot_seed}:{c}:{s}", s, cycle, trained.world, cfg.max_seconds, space, policy,
                            gate, cfg.every_n_ticks, cfg.hold, cfg.k_sigma, dict(cfg.teacher)) for s in seeds]
    walks = runner.map(run_watched_job, jobs, f"validate {robot_seed}")
    steps = runner.map(run_step_job, step_jobs(cycles, trained.world, [s + 5000 for s in seeds[:step_seeds]]),
                       "step test")
    plant = plant_gains(steps)
    cases, _, paired = ew.summarise(walks, set(run))
    report: dict[str, Any] = {"robot_seed": int(robot_seed), "validation_seeds": seeds,
                              "validation": {c: {"mean_m": cases[c]["mean_m"], "distances_m": cases[c]["distances_m"]}
                                             for c in run},
                              "paired": {k: v for k, v in paired.items() if k in ("c>a", "e>d", "f>e", "f>d")},
                              "plant": plant, "training": trained.training, "advice": trained.advice}
    agree, loops, lags = {}, {}, {}
    for c in ("c", "e", "f"):
        if c not in run:
            continue
        space = CASE_SPACE[c]
        w = [r for r in walks if r["key"].split(":")[1] == c]
        asked = np.concatenate([r["asked"] for r in w])
        wish = np.concatenate([r["teacher"] for r in w])
        dm = np.concatenate([r["deadman"] for r in w])
        logs = trained.logs[space] if c != "f" else []
        agree[c] = {"on_policy": agreement(asked[dm], wish[dm]), "teacher_would_intervene": float(dm.mean()),
                    "held_out_sessions": held_out_agreement(c, logs, cycles[space], trained.shipped.length,
                                                            cfg.lwr_bandwidth,
                                                            lambda lgs, cyc, c=c: ew.pipeline_demonstrations(lgs, cyc, cfg) if c == "c"
                                                            else ew.selected_demonstrations(lgs, cyc)[0])
                    if logs else []}
        pol = load_policy(trained.policies[c])
        mu = smoothed_sensor_mean(cycles[space])[:, :2]
        k = policy_local_gain(pol, cycles[space].length, mu, AXES[space])
        p = np.array([plant[space]["walking"][ax]["dAcc_dC"] for ax in AXES[space]]).T  # (S, A)
        loops[c] = {"policy_gain_mean": k.mean(axis=0).tolist(), **loop_gain(k, p)}
    for space in ("joint", "task"):
        if trained.logs[space]:
            lags[space] = lag_structure(trained.logs[space], cycles[space])
    # The same lags on the policy's own walks (the applied correction against the sensors).
    on_policy_lags = {}
    for c in ("c", "e"):
        w = [r for r in walks if r["key"].split(":")[1] == c]
        if not w:
            continue
        curves = {}
        for r in w:
            if len(r["phase"]) < 4 * MAX_LAG_TICKS:
                continue
            dev = sensor_deviation(r["phase"], r["sensors"], cycles[CASE_SPACE[c]])
            for j in range(4):
                for s, sname in enumerate(ACC_NAMES):
                    curves.setdefault(f"{j}~{sname}", []).append(lagged_correlation(r["applied"][:, j], dev[:, s]))
        with warnings.catch_warnings():
            # A signal the policy never moved has no correlation at any lag: it stays NaN, said once here.
            warnings.simplefilter("ignore", RuntimeWarning)
            on_policy_lags[c] = {k: lag_summary(np.nanmean(np.array(v), axis=0)) for k, v in curves.items()}
    report.update(agreement=agree, loop=loops, lags=lags, on_policy_lags=on_policy_lags,
                  data=data_summary(trained, cycles, cfg.every_n_ticks, cfg.hold))
    report["plot"] = str(plot(report, out / "diagnosis.png"))
    report["validation_plot"] = str(ew.box_plot(cases, out / "validation.png",
                                                title=f"validation seeds, robot {robot_seed} (teacher watching)"))
    (out / "diagnosis.json").write_text(json.dumps(report, indent=1))
    return report


def plot(report: dict[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(16, 9))
    ax = axes[0, 0]
    labels, on, held = [], [], []
    for c, a in report["agreement"].items():
        for j, rec in enumerate(a["on_policy"]):
            labels.append(f"{c}{j}")
            on.append(rec["r2"])
            held.append(a["held_out_sessions"][j]["r2"] if a["held_out_sessions"] else np.nan)
    x = np.arange(len(labels))
    ax.bar(x - 0.2, np.clip(on, -1, 1), 0.4, label="on policy (validation)")
    ax.bar(x + 0.2, np.clip(held, -1, 1), 0.4, label="held-out teaching sessions")
    ax.set_xticks(x, labels)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_ylabel("R^2 against the teacher (clipped to -1)")
    ax.set_title("agreement of policy and teacher, per case and signal")
    ax.legend(fontsize=8)
    lags_s = np.arange(-MAX_LAG_TICKS, MAX_LAG_TICKS + 1) * TICK_S
    for ax, space in ((axes[0, 1], "joint"), (axes[0, 2], "task")):
        for k, v in report["lags"].get(space, {}).items():
            if k.split("~")[0].endswith("left"):
                ax.plot(lags_s, v["curve"], label=k)
        ax.axvline(0, color="k", lw=0.5)
        ax.set_xlabel("lag (s); > 0: the sensor after the correction")
        ax.set_ylabel("correlation")
        ax.set_title(f"teaching, {space} space: correction vs smoothed Acc", fontsize=10)
        if ax.get_legend_handles_labels()[1]:  # a run that taught one space only has no curves in the other
            ax.legend(fontsize=7)
    ax = axes[1, 0]
    for c, lp in report["loop"].items():
        ax.plot(lp["loop_max_eig_real"], label=f"({c}) max Re eig(plant @ policy)")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("walk phase t")
    ax.set_ylabel("loop gain (> 0: positive feedback)")
    ax.set_title("the closed loop's sign per phase (walking step test)")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    c = report["data"].get("c")
    if c:
        bins = np.arange(-128, 128)
        for j, name in ((0, "roll L on AccY"), (1, "pitch L on AccX")):
            counts = np.asarray(c["points_per_bin"][j])
            keep = counts > 0
            ax.scatter(bins[keep], np.asarray(c["bin_means"][j])[keep], s=np.sqrt(counts[keep]) * 2, label=name)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlim(-40, 40)
        ax.set_xlabel("V2 counts")
        ax.set_ylabel("mean correction (rad); dot size ~ sqrt(points)")
        ax.set_title("case (c)'s normal fits per bin (fig. 4.14)")
        ax.legend(fontsize=8)
    ax = axes[1, 2]
    v = report["validation"]
    order = list(v)
    ax.boxplot([v[k]["distances_m"] for k in order], tick_labels=order, showmeans=True)
    ax.set_ylabel("distance (m)")
    ax.set_title("validation seeds")
    fig.suptitle(f"mrmc experiment diagnose, robot {report['robot_seed']}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def summary_text(reports: list[dict[str, Any]]) -> str:
    lines = []
    for r in reports:
        v = r["validation"]
        lines.append(f"robot {r['robot_seed']}: validation means " + ", ".join(f"{c} {v[c]['mean_m']:.2f}" for c in v))
        for k, t in r["paired"].items():
            lo, hi = t["ci95_m"]
            lines.append(f"  {k:<4} mean diff {t['mean_difference_m']:+.2f} m [{lo:+.2f}, {hi:+.2f}] p = {t['p']:.3f}")
        for c, a in r["agreement"].items():
            on = " ".join(f"{x['sign_agreement']:.2f}/{x['r']:+.2f}/{x['r2']:+.2f}" for x in a["on_policy"])
            ho = " ".join(f"{x['sign_agreement']:.2f}/{x['r']:+.2f}/{x['r2']:+.2f}" for x in a["held_out_sessions"])
            lines.append(f"  ({c}) agreement sign/r/R2 per signal: on policy {on}; held-out sessions {ho}; "
                         f"teacher would intervene on {a['teacher_would_intervene']:.0%} of ticks")
        for space, lg in r["lags"].items():
            for k, x in lg.items():
                lines.append(f"  lag {space:<5} {k:<28} peak {x['peak_r']:+.2f} at {x['peak_lag_s']:+.2f} s, "
                             f"at 0: {x['r_at_0']:+.2f}")
        for space, ps in r["plant"].items():
            for posture, axes in ps.items():
                lines.append(f"  plant {space} {posture}: " + ", ".join(
                    f"{ax} dAccX,dAccY/dC = {g['dAcc_dC'][0]:+.1f},{g['dAcc_dC'][1]:+.1f}" for ax, g in axes.items()))
        for c, lp in r["loop"].items():
            lines.append(f"  ({c}) loop gain > 0 on {lp['positive_phases']}/{lp['phases']} phases; policy dC/dAcc "
                         f"mean {np.round(lp['policy_gain_mean'], 4).tolist()}")
        d = r["data"]
        lines.append(f"  data: keep rate joint {d.get('keep_rate_joint', float('nan')):.0%}, task "
                     f"{d.get('keep_rate_task', float('nan')):.0%} (thesis {d['thesis_keep_rate']:.0%}); "
                     f"teacher intervening joint {d.get('intervening_share_joint', float('nan')):.0%}, task "
                     f"{d.get('intervening_share_task', float('nan')):.0%}; case (c) holds "
                     f"{d['hold_ticks_case_c']} ticks (thesis 1)")
        for c in ("c", "e", "f"):
            if c in d:
                lines.append(f"  ({c}) {d[c]['points']} points, per phase {d[c]['points_per_phase']}; offset on the "
                             f"normal walk {np.round(d[c]['offset_on_normal_walk_mean'], 4).tolist()}, teacher mean "
                             f"{np.round(d[c]['teacher_mean_correction'], 4).tolist()}")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from tools.experiments import walk as ew
    ew.add_arguments(parser)
    parser.description = ("Why the learned corrections walk shorter: agreement, lags, loop sign and data, on "
                          "training and validation seeds only.")
    parser.set_defaults(out="experiment_diagnose")


def main(args: argparse.Namespace) -> int:
    from tools.experiments import walk as ew
    args.validation = True
    cfg = ew._config_from_args(args)
    if isinstance(cfg, str):
        log.error("%s", cfg)
        return 2
    try:
        # The training (advice, teaching, fits) is the walk experiment's cached jobs: a rerun with the
        # same training takes them from --cache (the diagnosis's own walks run again).
        cache = cache_from_args(args, cfg.out)
        runner = JobRunner(workers=cfg.workers, cluster=cfg.cluster, max_tasks_per_child=50, cache=cache)
    except ValueError as exc:
        log.error("%s", exc)
        return 2

    def run(r: JobRunner) -> dict[str, Any]:
        t0 = time.monotonic()
        reports = [diagnose_robot(r, cfg, rb, Path(cfg.out) / f"robot_{rb}") for rb in cfg.robot_seeds]
        result = {"robots": reports, "config": ew._config_dict(cfg), "wall_s": time.monotonic() - t0}
        (Path(cfg.out) / "diagnosis.json").write_text(json.dumps(result, indent=1))
        return result

    result = run_command(runner, run, lambda stop: ("interrupted", {}), out=Path(cfg.out), as_json=args.json)
    if cache is not None:
        cache.write_use(cfg.out)
    if isinstance(result, int):
        return result
    print_report(summary_text(result["robots"]), {"robots": [{k: v for k, v in r.items() if k not in ("lags",)}
                                                             for r in result["robots"]], "wall_s": result["wall_s"]},
                 as_json=args.json)
    return 0
