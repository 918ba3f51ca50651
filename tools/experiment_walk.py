"""``mrmc experiment walk``: thesis figure 4.17 in simulation (five cases, distance before falling).

    mrmc experiment walk --runs 20 --seed 0 --out runs/fig417 --train-minutes 10 --workers 2 --json

The cases (thesis 4.5), each run on the same held-out evaluation seeds with the default
uncertainty (pushes, noise, carpet, motor spread) until the robot falls or ``--max-seconds``:

- (a) open loop: the shipped walk cycle played back;
- (b) joint space, hand-tuned linear coupling C = A X + B on the torso angles, every N = 26 ticks
  (the N-th tick's correction is held until the next N-th tick; ``--no-hold`` applies it on the
  N-th tick only, fig. 4.15 literally, which barely moves a servo in 20 ms);
- (c) joint space, normal fits per accelerometer bin (256 bins, V2 counts), every N = 26 ticks,
  fitted from scripted-teacher joint-space sessions on the shipped cycle (roll on AccY, pitch on
  AccX: :data:`NF_INPUT_FOR_OUTPUT`);
- (d) open loop after advice operators: an A-OPI loop (fig. 4.4) in which the "teacher" tries
  a few ScaleSwing / ChangeFeetDistance / ChangeArms values on TRAINING seeds and keeps each
  that walks farther;
- (e) the advice-improved cycle + task space + LWR per phase over <t, AccX, AccY> + the anomaly
  gate (K = 3), fitted from scripted-teacher task-space sessions on the advice-improved cycle.
  The gate's band mu_s(t) +- K sigma_s(t) is re-estimated for the advice-improved cycle from its
  own training walks, on the smoothed sensors, with median / MAD (see :func:`advice_search`).

Besides the requested one-sided Mann-Whitney U tests, ``tests_paired`` holds one-sided Wilcoxon
signed-rank tests paired by seed (every case walks the same seeds: same pushes, same floor).

Seeds: evaluation ``S .. S+runs-1``; advice search ``S+20000..``; teaching ``S+10000..`` (joint)
and ``S+30000..`` (task): disjoint. Demonstrations are chosen with ``tools.selection.select``
(the "good correction" rule) against the sensor model of the cycle the session walked.

Outputs in ``--out``: ``fig4_17.png`` (horizontal box plot like the thesis's), ``results.json``,
the policies and the advice-improved cycle. The table (mean, median, max, fall fraction, runs at
the cap) and one-sided Mann-Whitney U tests go to stderr (stdout without ``--json``).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from tools import significance
from tools.jobs import Interrupted, JobRunner, add_runner_arguments, run_command
from tools.report import print_report

log = logging.getLogger("experiment.walk")

CASES: tuple[str, ...] = ("a", "b", "c", "d", "e")
CASE_LABELS: dict[str, str] = {
    "a": "(a) OL",
    "b": "(b) OL+JS+SS+HT+FC",
    "c": "(c) OL+JS+SS+NF+FC",
    "d": "(d) OL+AO",
    "e": "(e) OL+AO+TS+MS+LWR+AC",
}
# One-sided Mann-Whitney U (first walks farther than second): each case vs (a), and the
# comparisons the thesis discusses.
TEST_PAIRS: tuple[tuple[str, str], ...] = (
    ("b", "a"), ("c", "a"), ("d", "a"), ("e", "a"), ("c", "b"), ("d", "c"), ("e", "d"), ("e", "b"), ("e", "c"),
)
ALPHA = significance.ALPHA
EVERY_N_TICKS = 26
K_SIGMA = 3.0
BLEND_TICKS = 50

TRAIN_JOINT_SEED = 10000
ADVICE_SEED = 20000
TRAIN_TASK_SEED = 30000
# Teaching sessions are launched this many at a time (each wave's caps depend on the time left),
# a constant so that the sessions -- and the results -- do not depend on where the jobs run.
TEACH_WAVE = 4


@dataclass(frozen=True)
class ExperimentConfig:
    """One run of the experiment.

    Attributes:
        runs: evaluation runs per case.
        seed: first evaluation seed.
        out: output folder.
        train_minutes: simulated minutes of scripted teaching per space (joint, task).
        session_seconds: cap of one teaching session (a fall ends it earlier).
        max_seconds: evaluation episode cap (11.37 m at ~9 cm/s is ~130 s).
        workers: parallel processes on this machine (``cluster``: on a Dask cluster instead).
        advice_seeds: training seeds each advice candidate is tried on.
        advice_seconds: cap of an advice-search episode.
        hold: fixed-interval cases hold the N-th tick's correction until the next N-th tick.
        lwr_bandwidth: kernel width of case (e)'s locally weighted regression.
        cases: the cases to run (all five for the figure; fewer for quick checks).
    """

    runs: int = 20
    seed: int = 0
    out: str = "experiment_walk"
    train_minutes: float = 10.0
    session_seconds: float = 60.0
    max_seconds: float = 150.0
    workers: int = 2
    cluster: str | None = None
    advice_seeds: int = 8
    advice_seconds: float = 40.0
    hold: bool = True
    cases: tuple[str, ...] = CASES
    # Kernel width of case (e)'s LWR (Mahalanobis units); 1.0 is the thesis's kernel. On 24
    # training seeds (200-223, 40 s) 0.25 walked 0.30 +- 0.18 m farther than (d) where 1.0 walked
    # -0.04 +- 0.19 m, but the full run with 0.25 (evaluation seeds 1000-1029) still had (e) below
    # (d), so the default stays the thesis's.
    lwr_bandwidth: float = 1.0


# Candidate advice per operator, tried in this order (one A-OPI iteration per operator).
ADVICE_CANDIDATES: tuple[tuple[str, tuple[float, ...]], ...] = (
    ("ScaleSwing", (0.8, 0.6)),
    ("ChangeFeetDistance", (10.0, -10.0)),
    ("ChangeArms", (0.15, 0.3)),
)


# ---------------------------------------------------------------------------------------------
# Worker side: one episode per job; cycles and policies are loaded once per process.

_CACHE: dict[str, Any] = {}


def _cached(kind: str, path: str, load: Any) -> Any:
    # Keyed by the file's size and mtime too: a cluster worker outlives one run, and the next
    # run rewrites the same paths (advice candidates, policies) under the same --out.
    st = Path(path).stat()
    key = f"{kind}:{path}:{st.st_size}:{st.st_mtime_ns}"
    if key not in _CACHE:
        _CACHE[key] = load(path)
    return _CACHE[key]


def _cycle(path: str):
    from robot_side.walk.cycle import load_cycle

    return _cached("cycle", path, load_cycle)


def _policy(path: str | None):
    if path is None:
        return None
    from robot_side.mc.correction import load_policy

    return _cached("policy", path, load_policy)


def _hand_tuned():
    from robot_side.walk.policies import hand_tuned_linear

    return hand_tuned_linear()


def eval_job(job: dict[str, Any]) -> dict[str, Any]:
    """One evaluation (or advice-search) episode: ``job`` names the cycle, policy and gate."""
    from robot_side.walk.controller import MCWalkController
    from sim_bridge.episodes import engine_stand_pose_rad, run_episode

    cycle = _cycle(job["cycle"])
    policy = _hand_tuned() if job.get("policy") == "hand_tuned" else _policy(job.get("policy"))
    posture = engine_stand_pose_rad()
    options: dict[str, Any] = {}
    if policy is not None:
        options["gate"] = job["gate"]
        if job["gate"] == "every_nth":
            options.update(every_n_ticks=EVERY_N_TICKS, hold=bool(job.get("hold", True)))
        elif job["gate"] == "anomaly":
            # The advice-improved cycle's band is estimated on the smoothed sensors already.
            options.update(k_sigma=K_SIGMA, band=job.get("band", "raw"))
    ctl = MCWalkController(cycle, policy, start_posture_rad=posture, blend_ticks=BLEND_TICKS, **options)
    record = job.get("record_sensors", False)
    rows: list[tuple[int, np.ndarray]] = []
    applied = [0]

    def observer(tick: int, frame: Any, command: np.ndarray, truth: Any) -> None:
        step = ctl.last_step
        if step is not None and step.applied:
            applied[0] += 1
        if record and step is not None and step.phase >= 0:
            # The smoothed sensors: what the anomaly gate and the selection rule compare.
            rows.append((step.phase, np.array(step.sensors, dtype=float)))

    t0 = time.perf_counter()
    res = run_episode(ctl, seed=int(job["seed"]), uncertainty="default", max_seconds=float(job["max_seconds"]),
                      initial_posture_rad=posture, observer=observer)
    out = {"key": job["key"], "seed": res.seed, "distance_m": res.distance_m, "fell": res.fell,
           "time_s": res.time_s, "capped": (not res.fell) and res.time_s >= float(job["max_seconds"]) - 1e-6,
           "applied_ticks": applied[0], "wall_s": time.perf_counter() - t0}
    if record:
        # Drop the last 2 s before a fall: the sensor model is of walking without balance loss.
        keep = len(rows) - (100 if res.fell else 0)
        rows = rows[: max(0, keep)]
        out["phases"] = np.array([r[0] for r in rows], dtype=np.int64)
        out["sensors"] = np.array([r[1] for r in rows], dtype=float).reshape(-1, 7)
    return out


def teach_job(job: dict[str, Any]) -> dict[str, Any]:
    """One in-process teaching session with the scripted teacher."""
    from teleop.teachers.walk_teacher import WalkTeacherConfig
    from tools.teaching_episode import run_teaching_session

    cycle = _cycle(job["cycle"])
    cfg = replace(WalkTeacherConfig(), space=job["space"], **job.get("teacher", {}))
    res = run_teaching_session(cycle, seed=int(job["seed"]), config=cfg, max_seconds=float(job["max_seconds"]))
    return {"key": job["key"], "summary": res.summary(), "log": res.log}


# ---------------------------------------------------------------------------------------------
# Driver side.


def _advice_op(name: str, value: float):
    from robot_side.walk.advice import ChangeArms, ChangeFeetDistance, ScaleSwing

    return {"ScaleSwing": lambda v: ScaleSwing(v), "ChangeFeetDistance": lambda v: ChangeFeetDistance(v),
            "ChangeArms": lambda v: ChangeArms(v)}[name](value)


def advice_search(runner: JobRunner, cycle_path: Path, cfg: ExperimentConfig, out: Path) -> tuple[Path, dict[str, Any]]:
    """The A-OPI loop (fig. 4.4) played by a teacher who watches training walks.

    Each iteration tries the candidates of one operator on the current best cycle and keeps the
    one whose mean distance on the training seeds is highest (the current cycle included), so
    advice is only accepted when it visibly helps. The chosen cycle's sensor model mu_s(t),
    sigma_s(t) is then re-estimated from its own training walks (the gate of case (e) must
    compare against the advice-improved walk's normal, not the original's).
    """
    from robot_side.walk.advice import apply_advice
    from robot_side.walk.cycle import load_cycle

    seeds = [cfg.seed + ADVICE_SEED + i for i in range(cfg.advice_seeds)]
    best_path = cycle_path
    best_ops: list[Any] = []
    history: list[dict[str, Any]] = []

    def evaluate(path: Path, label: str, record: bool = False) -> list[dict[str, Any]]:
        jobs = [{"key": f"{label}:{s}", "cycle": str(path), "policy": None, "seed": s,
                 "max_seconds": cfg.advice_seconds, "record_sensors": record} for s in seeds]
        return runner.map(eval_job, jobs, f"advice {label}"[:14])

    base = evaluate(best_path, "base", record=True)
    best_mean = float(np.mean([r["distance_m"] for r in base]))
    best_results = base
    history.append({"advice": [], "mean_m": best_mean})
    n = 0
    for name, values in ADVICE_CANDIDATES:
        current_best = None
        for v in values:
            n += 1
            ops = [*best_ops, _advice_op(name, v)]
            cand = apply_advice(load_cycle(cycle_path), ops)
            path = out / f"advice_candidate_{n}.npz"
            cand.save(path)
            res = evaluate(path, f"cand{n}", record=True)
            mean = float(np.mean([r["distance_m"] for r in res]))
            history.append({"advice": [{"operator": o.name, **o.args()} for o in ops], "mean_m": mean})
            log.info("advice %s: %.2f m mean on %d training seeds (best so far %.2f m)",
                     [f"{o.name}({next(iter(o.args().values())):g})" for o in ops], mean, len(seeds), best_mean)
            if mean > best_mean and (current_best is None or mean > current_best[0]):
                current_best = (mean, ops, path, res)
        if current_best is not None:
            best_mean, best_ops, best_path, best_results = current_best
    chosen = load_cycle(best_path)
    # Re-estimate the sensor model of the chosen cycle from its own walks, on the smoothed
    # sensors, robustly: median and 1.4826 MAD per phase. Pushes strike every few seconds, so
    # a plain standard deviation would take the disturbed ticks for "normal" and widen the
    # band until the anomaly gate opens only once the robot is past saving.
    phases = np.concatenate([r["phases"] for r in best_results if len(r["phases"])] or [np.zeros(0, dtype=np.int64)])
    sensors = np.concatenate([r["sensors"] for r in best_results if len(r["sensors"])] or [np.zeros((0, 7))])
    mean, std = np.array(chosen.sensor_mean), np.array(chosen.sensor_std)
    refit = 0
    for t in range(chosen.length):
        pick = sensors[phases == t]
        if len(pick) >= 10:
            med = np.median(pick, axis=0)
            mean[t], std[t] = med, np.maximum(1.4826 * np.median(np.abs(pick - med), axis=0), 1e-6)
            refit += 1
    from robot_side.walk.cycle import WalkCycle

    prov = dict(chosen.provenance)
    prov["sensor_model"] = {"source": "experiment walk: advice-search training walks", "seeds": seeds,
                            "phases_refit": refit, "sensors": "smoothed (running mean, window 5)",
                            "estimator": "median and 1.4826 * MAD per phase"}
    improved = WalkCycle(chosen.commands_rad, mean, std, chosen.period_s, prov)
    improved_path = out / "advice_improved_cycle.npz"
    improved.save(improved_path)
    info = {"chosen": [{"operator": o.name, **o.args()} for o in best_ops], "training_mean_m": best_mean,
            "training_seeds": seeds, "history": history}
    return improved_path, info


def teaching(runner: JobRunner, cycle_path: Path, space: str, first_seed: int, cfg: ExperimentConfig,
             teacher: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
    """Scripted-teacher sessions totalling ``train_minutes`` of simulated time; the selected points."""
    from robot_side.walk.cycle import load_cycle
    from tools.selection import select
    from tools.walk_log import concat

    cycle = load_cycle(cycle_path)
    budget_s = cfg.train_minutes * 60.0
    # Sessions end early when the robot falls; launch enough sessions in waves to fill the budget.
    sessions: list[dict[str, Any]] = []
    logs: list[Any] = []
    seed = first_seed
    total_s = 0.0
    while total_s < budget_s - 1e-9:
        remaining = budget_s - total_s
        n = max(1, min(TEACH_WAVE, int(math.ceil(remaining / max(cfg.session_seconds, 1e-9) * 2))))
        jobs = [{"key": f"teach-{space}:{seed + i}", "cycle": str(cycle_path), "space": space, "seed": seed + i,
                 "max_seconds": min(cfg.session_seconds, remaining), "teacher": teacher or {}} for i in range(n)]
        seed += n
        for r in runner.map(teach_job, jobs, f"teach {space}"):
            if total_s >= budget_s - 1e-9:
                break
            sessions.append(r["summary"])
            logs.append(r["log"])
            total_s += r["summary"]["time_s"]
    selected = []
    reports = []
    for lg in logs:
        sel = select(lg, cycle)
        selected.append(lg.slice(sel.mask))
        reports.append(sel.report)
    demo = concat(selected) if selected else None
    keys = ("total", "intervening", "candidates")
    info = {
        "space": space,
        "sessions": len(sessions),
        "seconds": total_s,
        "session_distance_mean_m": float(np.mean([s["distance_m"] for s in sessions])) if sessions else 0.0,
        "ticks": int(sum(r["total"] for r in reports)),
        "intervening_ticks": int(sum(r.get("intervening", 0) for r in reports)),
        "candidates": int(sum(r.get("candidates", 0) for r in reports)),
        "selected": 0 if demo is None else len(demo),
        "first_seed": first_seed,
    }
    info.update({k: int(sum(r.get(k, 0) for r in reports)) for k in reports[0] if k not in keys
                 and isinstance(reports[0][k], (int, np.integer))} if reports else {})
    return demo, info


# Which accelerometer axis each joint-space signal is fitted on (indices into <AccX, AccY>). The
# thesis's fig. 4.14 pairs AccX with roll and AccY with pitch; on the simulated Nao (NAOqi axes:
# x forward, y left) the roll corrections follow AccY and the pitch corrections AccX, so the
# single-sensor association uses the axis that carries the tilt the teacher answered.
NF_INPUT_FOR_OUTPUT: tuple[int, int, int, int] = (1, 0, 1, 0)


def fit_nf_case_c(acc_counts: np.ndarray, corrections_rad: np.ndarray):
    """Case (c): 256-bin normal fits, C_roll_{L,R} on AccY counts, C_pitch_{L,R} on AccX counts."""
    from robot_side.mc.generalisers import NormalFitPerBin
    from robot_side.walk.joint_space import SIGNAL_NAMES
    from robot_side.walk.policies import NF_STATE

    return NormalFitPerBin.fit(acc_counts, corrections_rad, state_names=NF_STATE, action_names=SIGNAL_NAMES,
                               input_for_output=NF_INPUT_FOR_OUTPUT, bin_low=-128, bin_high=127,
                               min_points=3, empty="nearest")


def fit_policies(demo_joint: Any, demo_task: Any, cycle_len: int, out: Path, *,
                 lwr_bandwidth: float = 1.0) -> dict[str, str | None]:
    """Case (c)'s normal fits and case (e)'s LWR from the selected demonstrations; saved files."""
    from robot_side.mc.correction import save_policy
    from robot_side.walk.policies import NF_STATE, fit_lwr, walk_state_matrix

    paths: dict[str, str | None] = {"c": None, "e": None}
    if demo_joint is not None and len(demo_joint) > 0:
        counts = walk_state_matrix(NF_STATE, demo_joint.phase, demo_joint.sensors_smoothed)
        nf = fit_nf_case_c(counts, demo_joint.received)
        p = out / "policy_c_nf.npz"
        save_policy(nf, p, {"source": "experiment walk: scripted teacher, joint space", "points": len(demo_joint)})
        paths["c"] = str(p)
    if demo_task is not None and len(demo_task) > 0:
        counts = walk_state_matrix(NF_STATE, demo_task.phase, demo_task.sensors_smoothed)
        lwr = fit_lwr(demo_task.phase, counts, demo_task.received, cycle_length=cycle_len, bandwidth=lwr_bandwidth)
        p = out / "policy_e_lwr.npz"
        save_policy(lwr, p, {"source": "experiment walk: scripted teacher, task space", "points": len(demo_task),
                             "bandwidth": lwr_bandwidth})
        paths["e"] = str(p)
    return paths


def case_stats(results: list[dict[str, Any]]) -> dict[str, Any]:
    d = [float(r["distance_m"]) for r in results]
    return {
        "distances_m": d,
        "seeds": [int(r["seed"]) for r in results],
        "mean_m": float(np.mean(d)) if d else 0.0,
        "median_m": float(np.median(d)) if d else 0.0,
        "max_m": float(np.max(d)) if d else 0.0,
        "min_m": float(np.min(d)) if d else 0.0,
        "fall_fraction": float(np.mean([r["fell"] for r in results])) if results else 0.0,
        "capped_runs": int(sum(bool(r["capped"]) for r in results)),
        "mean_time_s": float(np.mean([r["time_s"] for r in results])) if results else 0.0,
        "applied_ticks_mean": float(np.mean([r["applied_ticks"] for r in results])) if results else 0.0,
    }


def mann_whitney_tests(cases: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """One-sided Mann-Whitney U, H1: the first case walks farther than the second."""
    return {f"{x}>{y}": significance.mann_whitney_greater(cases[x]["distances_m"], cases[y]["distances_m"])
            for x, y in TEST_PAIRS if cases[x]["distances_m"] and cases[y]["distances_m"]}


def paired_tests(cases: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """One-sided Wilcoxon signed-rank tests paired by seed (every case runs the same seeds, so
    the same pushes and floor): H1, the first case walks farther on the same seed."""
    tests: dict[str, Any] = {}
    for x, y in TEST_PAIRS:
        by_seed_y = dict(zip(cases[y].get("seeds", []), cases[y]["distances_m"]))
        d = [dx - by_seed_y[s] for s, dx in zip(cases[x].get("seeds", []), cases[x]["distances_m"]) if s in by_seed_y]
        if len(d) < 2:
            continue
        tests[f"{x}>{y}"] = {**significance.wilcoxon_greater(d), "mean_difference_m": float(np.mean(d))}
    return tests


def table_text(cases: dict[str, dict[str, Any]], tests: dict[str, Any],
               paired: dict[str, Any] | None = None) -> str:
    lines = [f"{'case':<26} {'n':>3} {'mean m':>7} {'median':>7} {'max m':>7} {'falls':>6} {'capped':>6}"]
    for c in CASES:
        s = cases[c]
        lines.append(f"{CASE_LABELS[c]:<26} {len(s['distances_m']):>3d} {s['mean_m']:>7.2f} {s['median_m']:>7.2f}"
                     f" {s['max_m']:>7.2f} {s['fall_fraction']:>6.0%} {s['capped_runs']:>6d}")
    lines.append("")
    lines.append(f"one-sided Mann-Whitney U (H1: first walks farther), alpha = {ALPHA}")
    for k, t in tests.items():
        lines.append(f"  {k:<6} U = {t['u']:7.1f}  p = {t['p']:.4f}  {'significant' if t['significant'] else 'not significant'}")
    if paired:
        lines.append("paired by seed, one-sided Wilcoxon signed-rank (same pushes and floor per seed)")
        for k, t in paired.items():
            lines.append(f"  {k:<6} mean diff {t['mean_difference_m']:+6.2f} m  p = {t['p']:.4f}  "
                         f"{'significant' if t['significant'] else 'not significant'}")
    return "\n".join(lines)


def box_plot_rows(cases: dict[str, dict[str, Any]]) -> list[str]:
    """The cases fig. 4.17's box plot draws, bottom to top: only those that ran ((a) on top, as in the thesis)."""
    return [c for c in reversed(CASES) if cases[c].get("ran", True)]


def box_plot(cases: dict[str, dict[str, Any]], path: Path, *, title: str) -> Path:
    """Horizontal boxes per case, like fig. 4.17: mean line, whiskers to min and max, IQR boxes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    order = box_plot_rows(cases)
    data = [np.asarray(cases[c]["distances_m"], dtype=float) * 100.0 for c in order]
    fig, ax = plt.subplots(figsize=(10, 1.6 + 0.6 * len(order)))
    ax.boxplot(data, orientation="horizontal", whis=(0, 100), showmeans=True, meanline=True,
               medianprops={"linestyle": ":", "color": "grey"},
               meanprops={"linestyle": "-", "color": "black", "linewidth": 2})
    ax.set_yticks(range(1, len(order) + 1), [CASE_LABELS[c] for c in order])
    ax.set_xlabel("distance traveled before falling (cm)   [thick: mean, dotted: median, whiskers: min-max]")
    ax.set_title(title, fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _runner(cfg: ExperimentConfig) -> JobRunner:
    # A fresh worker process every 50 episodes keeps PyBullet's memory in check.
    return JobRunner(workers=cfg.workers, cluster=cfg.cluster, max_tasks_per_child=50)


def summarise(results: list[dict[str, Any]], run: set[str]) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """(case statistics, Mann-Whitney tests, paired tests) of the evaluation runs in ``results``."""
    cases = {c: case_stats([r for r in results if r["key"].startswith(c + ":")]) for c in CASES}
    for c in CASES:
        cases[c]["ran"] = c in run
    return cases, mann_whitney_tests(cases), paired_tests(cases)


_RUN_FIELDS = ("key", "seed", "distance_m", "fell", "time_s", "capped")


def partial_report(stop: Interrupted, cfg: ExperimentConfig) -> tuple[str, dict[str, Any]]:
    """The table of the evaluation runs finished before Ctrl-C (no plot: the exit must be quick)."""
    evaluation = stop.results("evaluation")
    cases, tests, paired = summarise(evaluation, set(cfg.cases))
    return table_text(cases, tests, paired), {"cases": cases, "tests": tests, "tests_paired": paired,
                                              "runs_finished": [{k: r[k] for k in _RUN_FIELDS} for r in stop.results()
                                                                if "distance_m" in r],
                                              "config": asdict(cfg)}


def run_experiment(cfg: ExperimentConfig, runner: JobRunner | None = None) -> dict[str, Any]:
    """The five cases; ``runner`` (default: one made from ``cfg``, opened and closed here) runs the episodes."""
    if runner is None:
        with _runner(cfg) as own:
            return run_experiment(cfg, own)
    from robot_side.walk.cycle import default_cycle_path, load_cycle

    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    shipped = default_cycle_path()
    t_start = time.monotonic()
    run = set(cfg.cases)
    shipped_len = load_cycle(shipped).length
    improved_path, advice_info = shipped, {"chosen": [], "training_seeds": []}
    if run & {"d", "e"}:
        # (d) A-OPI on training seeds.
        improved_path, advice_info = advice_search(runner, shipped, cfg, out)
    # Teaching sessions: joint space on the shipped cycle, task space on the improved one.
    demo_joint = demo_task = None
    teach_joint = teach_task = None
    if "c" in run:
        demo_joint, teach_joint = teaching(runner, shipped, "joint", cfg.seed + TRAIN_JOINT_SEED, cfg)
    if "e" in run:
        demo_task, teach_task = teaching(runner, improved_path, "task", cfg.seed + TRAIN_TASK_SEED, cfg)
    policies = fit_policies(demo_joint, demo_task, shipped_len, out, lwr_bandwidth=cfg.lwr_bandwidth)
    specs = {
        "a": {"cycle": str(shipped), "policy": None, "gate": None},
        "b": {"cycle": str(shipped), "policy": "hand_tuned", "gate": "every_nth"},
        "c": {"cycle": str(shipped), "policy": policies["c"], "gate": "every_nth"},
        "d": {"cycle": str(improved_path), "policy": None, "gate": None},
        "e": {"cycle": str(improved_path), "policy": policies["e"], "gate": "anomaly"},
    }
    seeds = [cfg.seed + i for i in range(cfg.runs)]
    jobs = [{"key": f"{c}:{s}", **specs[c], "seed": s, "max_seconds": cfg.max_seconds, "hold": cfg.hold}
            for s in seeds for c in CASES if c in run]
    results = runner.map(eval_job, jobs, "evaluation")
    cases, tests, paired = summarise(results, run)
    title = (f"fig. 4.17 in simulation: {cfg.runs} runs per case, default uncertainty, "
             f"cap {cfg.max_seconds:g} s")
    png = box_plot(cases, out / "fig4_17.png", title=title)
    mean_ok = all(cases[c]["mean_m"] > cases["a"]["mean_m"] for c in "bcde")
    e_best = all(cases["e"]["mean_m"] >= cases[c]["mean_m"] for c in "abcd")
    if set(cfg.cases) != set(CASES):
        mean_ok = e_best = None
    result = {
        "cases": cases,
        "tests": tests,
        "tests_paired": paired,
        "labels": CASE_LABELS,
        "acceptance": {"every_case_beats_a_on_mean": mean_ok, "e_farthest": e_best},
        "advice": advice_info,
        "training": {"joint": teach_joint, "task": teach_task},
        "policies": policies,
        "cycles": {"shipped": str(shipped), "advice_improved": str(improved_path)},
        "evaluation_seeds": seeds,
        "config": asdict(cfg),
        "plot": str(png),
        "wall_s": time.monotonic() - t_start,
    }
    (out / "results.json").write_text(json.dumps(result, indent=1))
    return result


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "Reproduce thesis figure 4.17 (five walk cases) in simulation."
    d = ExperimentConfig()
    parser.add_argument("--runs", type=int, default=d.runs, help=f"evaluation runs per case (default {d.runs})")
    parser.add_argument("--seed", type=int, default=d.seed, help="first evaluation seed (default 0)")
    parser.add_argument("--out", default=d.out, help=f"output folder (default {d.out})")
    parser.add_argument("--train-minutes", type=float, default=d.train_minutes,
                        help=f"simulated minutes of scripted teaching per space (default {d.train_minutes:g})")
    parser.add_argument("--max-seconds", type=float, default=d.max_seconds,
                        help=f"evaluation episode cap in simulated seconds (default {d.max_seconds:g})")
    add_runner_arguments(parser, workers_default=d.workers)
    parser.add_argument("--advice-seeds", type=int, default=d.advice_seeds,
                        help=f"training seeds per advice candidate (default {d.advice_seeds})")
    parser.add_argument("--advice-seconds", type=float, default=d.advice_seconds,
                        help=f"cap of an advice-search episode (default {d.advice_seconds:g})")
    parser.add_argument("--session-seconds", type=float, default=d.session_seconds,
                        help=f"cap of one teaching session (default {d.session_seconds:g})")
    parser.add_argument("--no-hold", action="store_true",
                        help="fixed-interval cases apply the correction on the N-th tick only (fig. 4.15 literally)")
    parser.add_argument("--lwr-bandwidth", type=float, default=d.lwr_bandwidth,
                        help=f"kernel width of case (e)'s LWR, Mahalanobis units (default {d.lwr_bandwidth:g}; thesis 1)")
    parser.add_argument("--cases", default="".join(CASES),
                        help="which cases to run, e.g. 'ade' for a quick check (default: all five)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    for name, ok in (("--runs", args.runs >= 1),
                     ("--train-minutes", args.train_minutes > 0), ("--max-seconds", args.max_seconds > 0),
                     ("--advice-seeds", args.advice_seeds >= 1), ("--advice-seconds", args.advice_seconds > 0),
                     ("--session-seconds", args.session_seconds > 0), ("--lwr-bandwidth", args.lwr_bandwidth > 0)):
        if not ok:
            log.error("%s is out of range", name)
            return 2
    cases = tuple(c for c in CASES if c in args.cases)
    if not cases or set(args.cases) - set(CASES):
        log.error("--cases %r: choose letters from %s", args.cases, "".join(CASES))
        return 2
    cfg = ExperimentConfig(cases=cases, runs=args.runs, seed=args.seed, out=args.out, train_minutes=args.train_minutes,
                           session_seconds=args.session_seconds, max_seconds=args.max_seconds,
                           workers=args.workers, advice_seeds=args.advice_seeds,
                           advice_seconds=args.advice_seconds, hold=not args.no_hold,
                           lwr_bandwidth=args.lwr_bandwidth, cluster=args.cluster)
    try:
        runner = _runner(cfg)
    except ValueError as exc:
        log.error("%s", exc)
        return 2
    result = run_command(runner, lambda r: run_experiment(cfg, r), lambda stop: partial_report(stop, cfg),
                         out=Path(cfg.out), as_json=args.json)
    if isinstance(result, int):
        return result
    print_report(table_text(result["cases"], result["tests"], result.get("tests_paired")), result,
                 as_json=args.json)
    if not args.json:
        print(f"plot: {result['plot']}")
    return 0
