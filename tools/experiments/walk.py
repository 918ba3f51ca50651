"""``mrmc experiment walk``: thesis figure 4.17 in simulation (the cases, distance before falling).

    mrmc experiment walk --preregistration tools/experiments/preregistration/fig417_servo.toml --out runs/fig417 --workers 2
    mrmc experiment walk --runs 20 --seed 0 --out runs/fig417 --train-minutes 10 --workers 2 --json

With ``--preregistration`` the whole design (world, robots, seeds, teaching, advice, LWR, K,
runs, cap, tests) comes from the file, and the report names the file's commit and says
"pre-registered", or "exploratory" when the file read is not the committed one.

The cases (thesis 4.5), each run per robot on the same held-out evaluation seeds in the world
given (``--uncertainty``, default the servo world; ``pushes`` is the previous push world) until
the robot falls or ``--max-seconds``:

- (a) open loop: the shipped walk cycle played back;
- (b) joint space, hand-tuned linear coupling C = A X + B on the torso angles, every N = 26 ticks
  (the N-th tick's correction is held until the next N-th tick; ``--no-hold`` applies it on the
  N-th tick only, fig. 4.15 literally, which barely moves a servo in 20 ms);
- (c) joint space, normal fits per accelerometer bin (256 bins, V2 counts), every N = 26 ticks,
  fitted from scripted-teacher joint-space sessions on the shipped cycle (roll on AccY, pitch on
  AccX: :data:`tools.experiments.walk_jobs.NF_INPUT_FOR_OUTPUT`);
- (d) open loop after advice operators: an A-OPI loop (fig. 4.4) in which the "teacher" tries
  a few ScaleSwing / ChangeFeetDistance / ChangeArms values on TRAINING seeds and keeps each
  that walks farther;
- (e) the advice-improved cycle + task space + LWR per phase over <t, AccX, AccY> + the anomaly
  gate (K = 3), fitted from scripted-teacher task-space sessions on the advice-improved cycle.
  The gate's band mu_s(t) +- K sigma_s(t) is re-estimated for the advice-improved cycle from its
  own training walks, on the smoothed sensors, with median / MAD (see :func:`advice_search`);
- (f) beyond the thesis: (e) fitted from the same task-space sessions with each correction paired
  with the state it answered, the teacher's reaction delay estimated per session by
  cross-correlation (:mod:`tools.logs.teacher_delay`; thesis chapter 8 names the reaction as a limit).

Every robot (``--robots``: robot seeds, one physical robot each) gets its own advice search,
teaching and policies; its results go to ``OUT/robot_R/``, the pooled table and box plot
(pairs keyed by robot and seed) to ``OUT``.

Besides the requested one-sided Mann-Whitney U tests, ``tests_paired`` holds one-sided Wilcoxon
signed-rank tests paired by seed (every case walks the same seeds: same pushes, same floor).

Seeds: evaluation ``S .. S+runs-1``; advice search ``S+20000..``; teaching ``S+10000..`` (joint)
and ``S+30000..`` (task): disjoint. Demonstrations are chosen with ``tools.logs.selection.select``
(the "good correction" rule) against the sensor model of the cycle the session walked.

Outputs in ``--out``: ``fig4_17.png`` (horizontal box plot like the thesis's), ``results.json``,
the policies and the advice-improved cycle. The table (mean, median, max, fall fraction, runs at
the cap) and one-sided Mann-Whitney U tests go to stderr (stdout without ``--json``). Capped runs
count at the distance they reached (right-censored: a conservative count for the case that
walked farther); the table says how many there were.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.walk.controller import DEFAULT_BLEND_TICKS
from sim_bridge.walk_uncertainty import UNCERTAINTY_LEVEL_NAMES, UncertaintyConfig, resolve_uncertainty
from tools.experiments import significance
from tools.jobs import Interrupted, JobRunner, Node, add_runner_arguments, prefixed, run_command, run_graph
from tools.experiments.preregistration import PAIRINGS
from tools.report import print_report
from tools.experiments.walk_jobs import (FIT_KIND, EpisodeJob, FitJob, TeachingJob, run_episode_job, run_fit_job,
                                         run_teaching_job)
from tools.experiments.plots import CASE_LABELS, box_plot, box_plot_rows  # noqa: F401  (re-exported)
from tools.result_cache import ResultCache, add_cache_arguments, cache_from_args

log = logging.getLogger("experiment.walk")

CASES: tuple[str, ...] = tuple(CASE_LABELS)
THESIS_CASES: tuple[str, ...] = ("a", "b", "c", "d", "e")
# The labels live with the plots (tools.experiments.plots); the same dict.
# One-sided Mann-Whitney U (first walks farther than second): each case vs (a), and the
# comparisons the thesis discusses.
TEST_PAIRS: tuple[tuple[str, str], ...] = (
    ("b", "a"), ("c", "a"), ("d", "a"), ("e", "a"), ("c", "b"), ("d", "c"), ("e", "d"), ("e", "b"), ("e", "c"),
    ("f", "a"), ("f", "e"),
)
ALPHA = significance.ALPHA
EVERY_N_TICKS = 26
K_SIGMA = 3.0

TRAIN_JOINT_SEED = 10000
ADVICE_SEED = 20000
TRAIN_TASK_SEED = 30000
# Validation walks (``--validation``): the pipeline is developed on these, never on the
# evaluation seeds. Every range is SEED_RANGE wide, so no two ever share a seed.
VALIDATION_SEED = 40000
SEED_RANGE = 10000
SEED_TABLE: dict[str, int] = {"evaluation": 0, "teaching (joint)": TRAIN_JOINT_SEED, "advice search": ADVICE_SEED,
                              "teaching (task)": TRAIN_TASK_SEED, "validation": VALIDATION_SEED}
# Pairings of a correction with a state (``ExperimentConfig.pairing``): tools.experiments.preregistration.PAIRINGS.
# The shortest reaction delay the reaction_delay pairing considers: the sensors' running mean
# (5 ticks) lets a correction's own consequence into the state within this time.
PAIRING_MIN_LAG_S = 0.1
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
        cases: the cases to run (all six for the figure; fewer for quick checks).
        world: the simulated world (an ``UncertaintyConfig``; its robot seed is replaced by each
            of ``robot_seeds``).
        robot_seeds: the physical robots, each with its own search, teaching and evaluation.
        every_n_ticks: N of cases (b) and (c).
        k_sigma: K of the anomaly gate of (e) and (f).
        delay_max_lag_s: the longest reaction delay case (f)'s estimate considers.
        teacher: WalkTeacherConfig overrides (none: the unchanged scripted teacher).
        advice_candidates: the advice tried, per operator, in order.
        validation: the cases walk the validation seeds, not the held-out evaluation seeds.
        pairing: how case (c) pairs each correction with a state (:data:`PAIRINGS`).
        preregistration: where the design came from (``Provenance.as_dict()``), or None.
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
    world: UncertaintyConfig = field(default_factory=lambda: resolve_uncertainty("servo"))
    robot_seeds: tuple[int, ...] = (0,)
    every_n_ticks: int = 26
    k_sigma: float = 3.0
    delay_max_lag_s: float = 1.0
    teacher: dict[str, Any] = field(default_factory=dict)
    advice_candidates: tuple[tuple[str, tuple[float, ...]], ...] = ()
    preregistration: dict[str, Any] | None = None
    validation: bool = False
    pairing: str = "same_tick"

    def candidates(self) -> tuple[tuple[str, tuple[float, ...]], ...]:
        return self.advice_candidates or ADVICE_CANDIDATES


# Candidate advice per operator, tried in this order (one A-OPI iteration per operator).
ADVICE_CANDIDATES: tuple[tuple[str, tuple[float, ...]], ...] = (
    ("ScaleSwing", (0.8, 0.6)),
    ("ChangeFeetDistance", (10.0, -10.0)),
    ("ChangeArms", (0.15, 0.3)),
)


# ---------------------------------------------------------------------------------------------
# Driver side.


def _advice_op(name: str, value: float):
    from robot_side.walk.advice import ChangeArms, ChangeFeetDistance, ScaleSwing

    return {"ScaleSwing": lambda v: ScaleSwing(v), "ChangeFeetDistance": lambda v: ChangeFeetDistance(v),
            "ChangeArms": lambda v: ChangeArms(v)}[name](value)


def advice_search(runner: JobRunner, cycle_path: Path, cfg: ExperimentConfig, out: Path,
                  world: UncertaintyConfig) -> tuple[Path, dict[str, Any]]:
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

    def walks(path: Path, label: str) -> list[EpisodeJob]:
        cycle = load_cycle(path)
        return [EpisodeJob(key=f"{label}:{s}", seed=s, cycle=cycle, world=world, max_seconds=cfg.advice_seconds,
                           blend_ticks=DEFAULT_BLEND_TICKS, record_sensors=True) for s in seeds]

    def mean_m(results: list[dict[str, Any]]) -> float:
        return float(np.mean([r["distance_m"] for r in results]))

    # The first iteration's candidates walk with the base cycle, each iteration's candidates
    # together: one stage per iteration, whatever the number of candidates.
    base_jobs = walks(best_path, "base")
    best_mean = best_results = None
    n = 0
    for it, (name, values) in enumerate(cfg.candidates()):
        tried: list[tuple[list[Any], Path, int]] = []
        jobs = list(base_jobs) if it == 0 else []
        for v in values:
            n += 1
            ops = [*best_ops, _advice_op(name, v)]
            cand = apply_advice(load_cycle(cycle_path), ops)
            path = out / f"advice_candidate_{n}.npz"
            cand.save(path)
            tried.append((ops, path, len(jobs)))
            jobs += walks(path, f"cand{n}")
        results = runner.map(run_episode_job, jobs, f"advice {it + 1}")
        if it == 0:
            best_results = results[: len(base_jobs)]
            best_mean = mean_m(best_results)
            history.append({"advice": [], "mean_m": best_mean})
        current_best = None
        for ops, path, first in tried:
            res = results[first: first + len(seeds)]
            mean = mean_m(res)
            history.append({"advice": [{"operator": o.name, **o.args()} for o in ops], "mean_m": mean})
            log.info("advice %s: %.2f m mean on %d training seeds (best so far %.2f m)",
                     [f"{o.name}({next(iter(o.args().values())):g})" for o in ops], mean, len(seeds), best_mean)
            if mean > best_mean and (current_best is None or mean > current_best[0]):
                current_best = (mean, ops, path, res)
        if current_best is not None:
            best_mean, best_ops, best_path, best_results = current_best
    if best_results is None:  # no candidates at all: the base cycle's walks alone
        best_results = runner.map(run_episode_job, base_jobs, "advice 1")
        best_mean = mean_m(best_results)
        history.append({"advice": [], "mean_m": best_mean})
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
             world: UncertaintyConfig) -> tuple[Any, dict[str, Any], list[Any]]:
    """Scripted-teacher sessions totalling ``train_minutes`` of simulated time: the selected
    points, a summary, and the sessions' logs."""
    from robot_side.walk.cycle import load_cycle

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
        jobs = [TeachingJob(key=f"teach-{space}:{seed + i}", seed=seed + i, cycle=cycle, world=world, space=space,
                            max_seconds=min(cfg.session_seconds, remaining), teacher=dict(cfg.teacher))
                for i in range(n)]
        seed += n
        for r in runner.map(run_teaching_job, jobs, f"teach {space}"):
            if total_s >= budget_s - 1e-9:
                break
            sessions.append(r["summary"])
            logs.append(r["log"])
            total_s += r["summary"]["time_s"]
    demo, reports = selected_demonstrations(logs, cycle)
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
    return demo, info, logs


def selected_demonstrations(logs: list[Any], cycle: Any) -> tuple[Any, list[dict[str, Any]]]:
    """The selection rule's picks of every session, stacked (None if there are no sessions)."""
    from tools.logs.selection import select
    from tools.logs.walk_log import concat

    selected, reports = [], []
    for lg in logs:
        sel = select(lg, cycle)
        selected.append(lg.slice(sel.mask))
        reports.append(sel.report)
    return (concat(selected) if selected else None), reports


def delay_paired_demonstrations(logs: list[Any], cycle: Any, max_lag_s: float,
                                min_lag_s: float = 0.0) -> tuple[Any, dict[str, Any]]:
    """Case (f): each session's reaction delay estimated (no shorter than ``min_lag_s``), its
    corrections paired with the state they answered, then selected as for (e)."""
    from tools.logs.teacher_delay import DelayEstimateError, delay_compensated, estimate_reaction_delay

    paired, lags = [], []
    for lg in logs:
        try:
            est = estimate_reaction_delay(lg, cycle=cycle, max_lag_s=max_lag_s, min_lag_s=min_lag_s)
        except DelayEstimateError as exc:
            log.info("case (f): %s; paired without a shift", exc)
            paired.append(lg)
            lags.append(None)
            continue
        shifted = delay_compensated(lg, est.lag_ticks)
        # A correction paired with a tick of the start blend (no phase yet) answers no cycle state.
        paired.append(shifted.slice(shifted.phase >= 0))
        lags.append(est.lag_s)
    demo, _ = selected_demonstrations(paired, cycle)
    known = [x for x in lags if x is not None]
    return demo, {"lag_s_per_session": lags, "lag_s_median": float(np.median(known)) if known else None,
                  "selected": 0 if demo is None else len(demo)}


def pipeline_demonstrations(logs: list[Any], cycle: Any, cfg: "ExperimentConfig") -> Any:
    """The demonstrations case (c) is fitted from, by ``cfg.pairing``: ``same_tick`` (each
    correction with the sensors of its own tick, the thesis's log) or ``reaction_delay`` (each with
    the state it answered, as case (f), lags of at least ``PAIRING_MIN_LAG_S``). Case (e) keeps
    the same-tick pairing, (f) the delay pairing: in task space the diagnosis found no sign flip
    at lag 0, in joint space roll it did (``mrmc experiment diagnose``)."""
    if cfg.pairing == "reaction_delay":
        return delay_paired_demonstrations(logs, cycle, cfg.delay_max_lag_s, PAIRING_MIN_LAG_S)[0]
    return selected_demonstrations(logs, cycle)[0]


def fit_policies(runner: JobRunner, demos: dict[str, Any], cycle_len: int, out: Path, *,
                 lwr_bandwidth: float = 1.0, robot: str = "robot") -> dict[str, str | None]:
    """The policies of the cases in ``demos`` (case -> selected demonstrations, None: not run):
    case (c)'s normal fits, case (e)'s LWR and case (f)'s (the delay-paired demonstrations), each
    fitted as a job (:func:`~tools.experiments.walk_jobs.run_fit_job`, so a rerun takes an
    unchanged fit from the cache); saved files."""
    from robot_side.mc.correction import save_policy

    what = {"c": "joint space", "e": "task space", "f": "task space, delay-paired"}
    paths: dict[str, str | None] = {c: None for c in demos}
    jobs = [FitJob(key=f"{robot}:fit {c}", case=c, demo=demo, cycle_length=cycle_len, lwr_bandwidth=lwr_bandwidth)
            for c, demo in demos.items() if demo is not None and len(demo) > 0]
    for job, fitted in zip(jobs, runner.map(run_fit_job, jobs, f"fit {''.join(j.case for j in jobs)}")):
        meta: dict[str, Any] = {"source": f"experiment walk: scripted teacher, {what[job.case]}",
                                "points": fitted["points"]}
        if job.case != "c":
            meta["bandwidth"] = lwr_bandwidth
        p = out / f"policy_{job.case}_{FIT_KIND[job.case]}.npz"
        save_policy(fitted["policy"], p, meta)
        paths[job.case] = str(p)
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
    the same floor and draws; pooled over robots, by robot and seed), with the 95 % interval of
    the mean paired difference: H1, the first case walks farther on the same seed."""
    tests: dict[str, Any] = {}
    for x, y in TEST_PAIRS:
        res = significance.paired_greater(dict(zip(cases[x].get("seeds", []), cases[x]["distances_m"])),
                                          dict(zip(cases[y].get("seeds", []), cases[y]["distances_m"])))
        if res["n_pairs"] >= 2:
            tests[f"{x}>{y}"] = res
    return tests


def table_text(cases: dict[str, dict[str, Any]], tests: dict[str, Any],
               paired: dict[str, Any] | None = None) -> str:
    lines = [f"{'case':<26} {'n':>3} {'mean m':>7} {'median':>7} {'max m':>7} {'falls':>6} {'capped':>6}"]
    for c in CASES:
        s = cases[c]
        if not s.get("ran", True):
            continue
        lines.append(f"{CASE_LABELS[c]:<26} {len(s['distances_m']):>3d} {s['mean_m']:>7.2f} {s['median_m']:>7.2f}"
                     f" {s['max_m']:>7.2f} {s['fall_fraction']:>6.0%} {s['capped_runs']:>6d}")
    lines.append("")
    lines.append(f"one-sided Mann-Whitney U (H1: first walks farther), alpha = {ALPHA}")
    for k, t in tests.items():
        lines.append(f"  {k:<6} U = {t['u']:7.1f}  p = {t['p']:.4f}  {'significant' if t['significant'] else 'not significant'}")
    if paired:
        lines.append("paired by seed, one-sided Wilcoxon signed-rank (same pushes and floor per seed)")
        for k, t in paired.items():
            lo, hi = t["ci95_m"]
            lines.append(f"  {k:<6} mean diff {t['mean_difference_m']:+6.2f} m  95% [{lo:+.2f}, {hi:+.2f}]  "
                         f"n = {t['n_pairs']:>3d}  p = {t['p']:.4f}  "
                         f"{'significant' if t['significant'] else 'not significant'}")
    return "\n".join(lines)


def _runner(cfg: ExperimentConfig, cache: ResultCache | None = None) -> JobRunner:
    # A fresh worker process every 50 episodes keeps PyBullet's memory in check.
    return JobRunner(workers=cfg.workers, cluster=cfg.cluster, max_tasks_per_child=50, cache=cache)


def summarise(results: list[dict[str, Any]], run: set[str]) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """(case statistics, Mann-Whitney tests, paired tests) of the evaluation runs in ``results``.

    A result's pairing key is its ``seed`` (one robot) or, pooled, ``pair`` (robot and seed)."""
    cases = {}
    for c in CASES:
        rows = [r for r in results if r["key"].split(":")[-2] == c]
        cases[c] = case_stats(rows)
        cases[c]["seeds"] = [r.get("pair", r["seed"]) for r in rows]
        cases[c]["ran"] = c in run
    return cases, mann_whitney_tests(cases), paired_tests(cases)


_RUN_FIELDS = ("key", "seed", "distance_m", "fell", "time_s", "capped")


def partial_report(stop: Interrupted, cfg: ExperimentConfig) -> tuple[str, dict[str, Any]]:
    """The table of the evaluation runs finished before Ctrl-C (no plot: the exit must be quick)."""
    evaluation = [_paired_key(r) for r in stop.results() if "distance_m" in r and r["key"].startswith("robot")]
    cases, tests, paired = summarise(evaluation, set(cfg.cases))
    return table_text(cases, tests, paired), {"cases": cases, "tests": tests, "tests_paired": paired,
                                              "runs_finished": [{k: r[k] for k in _RUN_FIELDS} for r in stop.results()
                                                                if "distance_m" in r],
                                              "config": _config_dict(cfg)}


def _paired_key(r: dict[str, Any]) -> dict[str, Any]:
    # "robot<R>:<case>:<seed>": pooled pairs are (robot, seed).
    robot = int(r["key"].split(":")[0][len("robot"):])
    return {**r, "pair": f"{robot}:{r['seed']}"}


def _config_dict(cfg: ExperimentConfig) -> dict[str, Any]:
    d = asdict(cfg)
    d["world"] = cfg.world.to_dict()
    return d


@dataclass
class TrainedRobot:
    """What one robot learned before any evaluation walk: its cycles, policies and teaching.

    Attributes:
        world: the simulated world with this robot's seed.
        shipped: the shipped cycle (cases a-c).
        improved_path: the advice-improved cycle's file (cases d-f; the shipped one without advice).
        advice: the advice search's record.
        training: the teaching summaries per space (and case f's delays).
        policies: the fitted policies' files per case (None: not fitted).
        logs: the teaching sessions' logs per space ("joint", "task").
        demos: the selected demonstrations per case ("c", "e", "f").
    """

    world: UncertaintyConfig
    shipped: Any
    improved_path: Path
    advice: dict[str, Any]
    training: dict[str, Any]
    policies: dict[str, str | None]
    logs: dict[str, list[Any]]
    demos: dict[str, Any]

    def case_specs(self) -> dict[str, tuple[Any, Any, str | None]]:
        """(cycle, policy, gate) of every case."""
        return {c: case_spec(c, self.shipped, self.improved_path, self.policies) for c in CASES}


# Priorities of the stages' jobs when they wait for the same workers: the critical path (advice
# search, then task-space teaching, then the cases fitted from it) first, the cases that need
# nothing learned last, so they fill the workers whenever a stage waits for its last jobs.
STAGE_PRIORITY: dict[str, int] = {"advice": 6, "teach task": 5, "fit ef": 5, "evaluate ef": 4, "teach joint": 3,
                                  "fit c": 3, "evaluate c": 2, "evaluate d": 2, "evaluate ab": 1}
# Which cases each evaluation stage walks, and the learning stages it waits for.
EVALUATION_STAGES: dict[str, tuple[str, tuple[str, ...]]] = {
    "evaluate ab": ("ab", ()), "evaluate c": ("c", ("fit c",)), "evaluate d": ("d", ("advice",)),
    "evaluate ef": ("ef", ("advice", "fit ef"))}


def training_graph(runner: JobRunner, cfg: ExperimentConfig, robot_seed: int, out: Path) -> dict[str, Node]:
    """One robot's learning as stages: advice search; joint-space teaching (on the shipped
    cycle) beside it; task-space teaching on the advice-improved cycle; the fits of (c) and of
    (e, f). Every stage's result is the part of :class:`TrainedRobot` it makes."""
    from robot_side.walk.cycle import default_cycle_path, load_cycle

    world = replace(cfg.world, robot_seed=int(robot_seed))
    shipped = default_cycle_path()
    run = set(cfg.cases)

    def advice(_: dict[str, Any]) -> tuple[Path, dict[str, Any]]:
        out.mkdir(parents=True, exist_ok=True)
        if run & {"d", "e", "f"}:  # (d) A-OPI on training seeds
            return advice_search(runner, shipped, cfg, out, world)
        return shipped, {"chosen": [], "training_seeds": []}

    def teach_joint(_: dict[str, Any]) -> dict[str, Any]:
        if "c" not in run:
            return {"demo": None, "info": None, "logs": []}
        demo, info, logs = teaching(runner, shipped, "joint", cfg.seed + TRAIN_JOINT_SEED, cfg, world)
        if cfg.pairing != "same_tick":
            demo = pipeline_demonstrations(logs, load_cycle(shipped), cfg)
        return {"demo": demo, "info": info, "logs": logs}

    def teach_task(needs: dict[str, Any]) -> dict[str, Any]:
        improved_path = needs["advice"][0]
        if not run & {"e", "f"}:
            return {"demo": None, "info": None, "logs": [], "delay_demo": None, "delay": None}
        demo, info, logs = teaching(runner, improved_path, "task", cfg.seed + TRAIN_TASK_SEED, cfg, world)
        delay_demo = delay = None
        if "f" in run:
            delay_demo, delay = delay_paired_demonstrations(logs, load_cycle(improved_path), cfg.delay_max_lag_s)
        return {"demo": demo, "info": info, "logs": logs, "delay_demo": delay_demo, "delay": delay}

    def fit(space: str) -> Callable[[dict[str, Any]], dict[str, str | None]]:
        def run_fit(needs: dict[str, Any]) -> dict[str, str | None]:
            taught = needs[f"teach {space}"]
            out.mkdir(parents=True, exist_ok=True)
            demos = {"c": taught["demo"]} if space == "joint" else {"e": taught["demo"], "f": taught["delay_demo"]}
            return fit_policies(runner, demos, load_cycle(shipped).length, out, lwr_bandwidth=cfg.lwr_bandwidth,
                                robot=f"robot{robot_seed}")
        return run_fit

    return {"advice": Node(advice, priority=STAGE_PRIORITY["advice"]),
            "teach joint": Node(teach_joint, priority=STAGE_PRIORITY["teach joint"]),
            "teach task": Node(teach_task, ("advice",), STAGE_PRIORITY["teach task"]),
            "fit c": Node(fit("joint"), ("teach joint",), STAGE_PRIORITY["fit c"]),
            "fit ef": Node(fit("task"), ("teach task",), STAGE_PRIORITY["fit ef"])}


def trained_robot(cfg: ExperimentConfig, robot_seed: int, done: dict[str, Any]) -> TrainedRobot:
    """The :class:`TrainedRobot` of a training graph's results."""
    from robot_side.walk.cycle import default_cycle_path, load_cycle

    improved_path, advice_info = done["advice"]
    joint, task = done["teach joint"], done["teach task"]
    policies = {"c": done["fit c"]["c"], "e": done["fit ef"]["e"], "f": done["fit ef"]["f"]}
    return TrainedRobot(world=replace(cfg.world, robot_seed=int(robot_seed)), shipped=load_cycle(default_cycle_path()),
                        improved_path=improved_path, advice=advice_info,
                        training={"joint": joint["info"], "task": task["info"], "delay": task["delay"]},
                        policies=policies, logs={"joint": joint["logs"], "task": task["logs"]},
                        demos={"c": joint["demo"], "e": task["demo"], "f": task["delay_demo"]})


def train_robot(runner: JobRunner, cfg: ExperimentConfig, robot_seed: int, out: Path) -> TrainedRobot:
    """One robot's advice search, teaching and fitted policies (training seeds only)."""
    return trained_robot(cfg, robot_seed, run_graph(runner, training_graph(runner, cfg, robot_seed, out)))


def case_job(cfg: ExperimentConfig, world: UncertaintyConfig, spec: tuple[Any, Any, str | None], seed: int,
             key: str, **extra: Any) -> EpisodeJob:
    """The episode of a case (its ``spec``: cycle, policy, gate) on ``seed`` with the experiment's gate settings."""
    cycle, policy, gate = spec
    return EpisodeJob(key=key, seed=seed, cycle=cycle, world=world, max_seconds=cfg.max_seconds,
                      policy=policy, gate=gate if policy else None, every_n_ticks=cfg.every_n_ticks, hold=cfg.hold,
                      k_sigma=cfg.k_sigma, blend_ticks=DEFAULT_BLEND_TICKS, **extra)


def case_spec(case: str, shipped: Any, improved_path: Path,
              policies: dict[str, str | None]) -> tuple[Any, Any, str | None]:
    """(cycle, policy, gate) of one case."""
    from robot_side.mc.correction import load_policy
    from robot_side.walk.cycle import load_cycle
    from robot_side.walk.policies import hand_tuned_linear

    def policy(c: str) -> Any:
        return load_policy(policies[c]) if policies.get(c) else None

    if case in "abc":
        return {"a": (shipped, None, None), "b": (shipped, hand_tuned_linear(), "every_nth"),
                "c": (shipped, policy("c"), "every_nth")}[case]
    improved = load_cycle(improved_path)
    return {"d": (improved, None, None), "e": (improved, policy("e"), "anomaly"),
            "f": (improved, policy("f"), "anomaly")}[case]


def robot_graph(runner: JobRunner, cfg: ExperimentConfig, robot_seed: int, out: Path) -> dict[str, Node]:
    """One robot's whole pipeline as stages: :func:`training_graph`, each case's evaluation
    walks as soon as what it walks is learned, and the robot's report (``"report"``)."""
    from robot_side.walk.cycle import default_cycle_path, load_cycle

    nodes = training_graph(runner, cfg, robot_seed, out)
    world = replace(cfg.world, robot_seed=int(robot_seed))
    run = set(cfg.cases)
    seeds = evaluation_seeds(cfg)

    def evaluate(cases: str) -> Callable[[dict[str, Any]], dict[str, Any]]:
        def walk(done: dict[str, Any]) -> dict[str, Any]:
            mine = [c for c in cases if c in run]
            if not mine:
                return {}
            improved_path = done["advice"][0] if "advice" in done else default_cycle_path()
            policies = {c: p for name, paths in done.items() if name.startswith("fit") for c, p in paths.items()}
            shipped = load_cycle(default_cycle_path())
            specs = {c: case_spec(c, shipped, improved_path, policies) for c in mine}
            jobs = [case_job(cfg, world, specs[c], s, f"robot{robot_seed}:{c}:{s}") for s in seeds for c in mine]
            return dict(zip((j.key for j in jobs), runner.map(run_episode_job, jobs, f"robot {robot_seed}")))
        return walk

    for name, (cases, needs) in EVALUATION_STAGES.items():
        nodes[name] = Node(evaluate(cases), needs, STAGE_PRIORITY[name])

    def report(done: dict[str, Any]) -> dict[str, Any]:
        trained = trained_robot(cfg, robot_seed, done)
        walked = {k: v for name in EVALUATION_STAGES for k, v in done[name].items()}
        results = [walked[f"robot{robot_seed}:{c}:{s}"] for s in seeds for c in CASES if c in run]
        cases, tests, paired = summarise(results, run)
        png = box_plot(cases, out / "fig4_17.png", title=_title(cfg, f"robot {robot_seed}"))
        result = {"robot_seed": int(robot_seed), "cases": cases, "tests": tests, "tests_paired": paired,
                  "advice": trained.advice, "training": trained.training, "policies": trained.policies,
                  "cycles": {"shipped": str(default_cycle_path()), "advice_improved": str(trained.improved_path)},
                  "evaluation_seeds": seeds, "seed_set": "validation" if cfg.validation else "evaluation",
                  "plot": str(png), "runs": [_paired_key(r) for r in results]}
        (out / "results.json").write_text(json.dumps(result, indent=1))
        return result

    nodes["report"] = Node(report, tuple(nodes))
    return nodes


# The parts of an episode's wall time (sim_bridge.episodes.EpisodeResult.cost_s) as the run's log names them.
COST_PARTS: dict[str, tuple[str, ...]] = {"physics": ("physics",), "builds": ("floor", "robot", "settle"),
                                          "actuation": ("actuation",), "sensors": ("sensors",)}


def cost_share_text(share: dict[str, float]) -> str:
    """One line of where the workers' time went: PyBullet's substeps, the episodes' builds, the
    servo model, the sensors, and the rest (controllers, teacher, logs, fits, the pool's hand-over)."""
    parts = {name: sum(share.get(k, 0.0) for k in keys) for name, keys in COST_PARTS.items()}
    parts["the rest"] = max(0.0, 1.0 - sum(parts.values()))
    return ", ".join(f"{name} {100 * v:.1f} %" for name, v in parts.items())


def expected_jobs(cfg: ExperimentConfig) -> int:
    """About how many jobs a run has (teaching sessions that fall early add more): the one bar's total."""
    run = set(cfg.cases)
    advice = (1 + sum(len(v) for _, v in cfg.candidates())) * cfg.advice_seeds if run & set("def") else 0
    sessions = math.ceil(cfg.train_minutes * 60.0 / cfg.session_seconds)
    teaching = sessions * (("c" in run) + bool(run & set("ef")))
    return len(cfg.robot_seeds) * (advice + teaching + len(run) * cfg.runs)


def run_robot(runner: JobRunner, cfg: ExperimentConfig, robot_seed: int, out: Path) -> dict[str, Any]:
    """Every case on one robot: its advice search, teaching, policies and evaluation runs."""
    return run_graph(runner, robot_graph(runner, cfg, robot_seed, out))["report"]


def evaluation_seeds(cfg: ExperimentConfig) -> list[int]:
    """The seeds the cases walk: the held-out evaluation seeds S .. S+runs-1, or with
    ``cfg.validation`` the validation seeds S+40000 .. (see :data:`SEED_TABLE`)."""
    if not 1 <= cfg.runs <= SEED_RANGE:
        raise ValueError(f"runs = {cfg.runs}: 1..{SEED_RANGE} (the seed ranges are {SEED_RANGE} wide)")
    first = cfg.seed + (VALIDATION_SEED if cfg.validation else 0)
    return [first + i for i in range(cfg.runs)]


def _title(cfg: ExperimentConfig, who: str) -> str:
    status = (cfg.preregistration or {}).get("status", "not pre-registered")
    commit = (cfg.preregistration or {}).get("commit")
    return (f"fig. 4.17 in simulation, {who}: {cfg.runs} runs per case, cap {cfg.max_seconds:g} s, "
            f"{status}" + (f" ({commit[:10]})" if commit else ""))


def run_experiment(cfg: ExperimentConfig, runner: JobRunner | None = None) -> dict[str, Any]:
    """Every case on every robot, then the pooled table; ``runner`` (default: one made from
    ``cfg``, opened and closed here) runs the episodes."""
    if runner is None:
        with _runner(cfg) as own:
            return run_experiment(cfg, own)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.monotonic()
    # Every robot's stages in one graph: the robots share the workers.
    nodes: dict[str, Node] = {}
    for r in cfg.robot_seeds:
        nodes.update(prefixed(robot_graph(runner, cfg, r, out / f"robot_{r}"), f"robot {r}: "))
    with runner.one_bar("experiment walk", expected_jobs(cfg)):
        done = run_graph(runner, nodes)
    use = runner.occupancy(time.monotonic() - t_start)
    (out / "workers_use.json").write_text(json.dumps(use, indent=1))
    if use["busy_share"] is not None:
        log.info("workers busy %.1f %% of the %.0f s run (%d jobs, %.0f s on %d workers)", 100 * use["busy_share"],
                 use["span_s"], use["jobs_run"], use["busy_s"], use["workers"])
    if use["cost_share"]:
        log.info("of the workers' time: %s", cost_share_text(use["cost_share"]))
    robots = [done[f"robot {r}: report"] for r in cfg.robot_seeds]
    run = set(cfg.cases)
    pooled_runs = [r for rb in robots for r in rb["runs"]]
    cases, tests, paired = summarise(pooled_runs, run)
    png = box_plot(cases, out / "fig4_17.png", title=_title(cfg, f"{len(robots)} robots pooled"))
    thesis_cases = [c for c in THESIS_CASES if c != "a"]
    mean_ok = all(cases[c]["mean_m"] > cases["a"]["mean_m"] for c in thesis_cases)
    e_best = all(cases["e"]["mean_m"] >= cases[c]["mean_m"] for c in "abcd")
    if not set(THESIS_CASES) <= run:
        mean_ok = e_best = None
    first = robots[0]
    result = {
        "cases": cases,
        "tests": tests,
        "tests_paired": paired,
        "labels": CASE_LABELS,
        "acceptance": {"every_case_beats_a_on_mean": mean_ok, "e_farthest": e_best},
        "robots": {str(rb["robot_seed"]): {k: rb[k] for k in ("cases", "tests_paired", "advice", "training",
                                                              "policies", "plot")} for rb in robots},
        # The first robot's, under the names a one-robot run has always had.
        "advice": first["advice"],
        "training": first["training"],
        "policies": first["policies"],
        "cycles": first["cycles"],
        "evaluation_seeds": first["evaluation_seeds"],
        "preregistration": cfg.preregistration,
        "config": _config_dict(cfg),
        "plot": str(png),
        "wall_s": time.monotonic() - t_start,
    }
    (out / "results.json").write_text(json.dumps(result, indent=1))
    return result


def config_from_preregistration(path: str, *, out: str, workers: int, cluster: str | None) -> ExperimentConfig:
    """The design of a pre-registration file as an experiment configuration."""
    from tools.experiments.preregistration import load_preregistration

    design = load_preregistration(path)
    return ExperimentConfig(
        runs=design.runs_per_case, seed=design.first_evaluation_seed, out=out, train_minutes=design.train_minutes,
        session_seconds=design.session_seconds, max_seconds=design.max_seconds, workers=workers, cluster=cluster,
        advice_seeds=design.advice_seeds, advice_seconds=design.advice_seconds, cases=design.cases,
        lwr_bandwidth=design.lwr_bandwidth, world=design.world, robot_seeds=design.robot_seeds,
        every_n_ticks=design.every_n_ticks, k_sigma=design.k_sigma, delay_max_lag_s=design.delay_max_lag_s,
        teacher=design.teacher, advice_candidates=design.advice_candidates, hold=design.hold, pairing=design.pairing,
        preregistration={**design.provenance.as_dict(), "primary_test": design.primary_test, "alpha": design.alpha})


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "Reproduce thesis figure 4.17 (the walk cases) in simulation."
    d = ExperimentConfig()
    parser.add_argument("--preregistration", default=None, metavar="FILE",
                        help="take the whole design from this pre-registration file (the options below are then "
                             "not allowed, except --out, --workers, --cluster, --cache, --no-cache, --json)")
    parser.add_argument("--runs", type=int, default=None, help=f"evaluation runs per case (default {d.runs})")
    parser.add_argument("--seed", type=int, default=None, help="first evaluation seed (default 0)")
    parser.add_argument("--out", default=d.out, help=f"output folder (default {d.out})")
    parser.add_argument("--train-minutes", type=float, default=None,
                        help=f"simulated minutes of scripted teaching per space (default {d.train_minutes:g})")
    parser.add_argument("--max-seconds", type=float, default=None,
                        help=f"evaluation episode cap in simulated seconds (default {d.max_seconds:g})")
    add_runner_arguments(parser, workers_default=d.workers)
    add_cache_arguments(parser)
    parser.add_argument("--advice-seeds", type=int, default=None,
                        help=f"training seeds per advice candidate (default {d.advice_seeds})")
    parser.add_argument("--advice-seconds", type=float, default=None,
                        help=f"cap of an advice-search episode (default {d.advice_seconds:g})")
    parser.add_argument("--session-seconds", type=float, default=None,
                        help=f"cap of one teaching session (default {d.session_seconds:g})")
    parser.add_argument("--no-hold", action="store_true", default=None,
                        help="fixed-interval cases apply the correction on the N-th tick only (fig. 4.15 literally)")
    parser.add_argument("--lwr-bandwidth", type=float, default=None,
                        help=f"kernel width of case (e)'s LWR, Mahalanobis units (default {d.lwr_bandwidth:g}; thesis 1)")
    parser.add_argument("--cases", default=None,
                        help="which cases to run, e.g. 'ade' for a quick check (default: all six)")
    parser.add_argument("--uncertainty", default=None,
                        help=f"the world: a level ({', '.join(UNCERTAINTY_LEVEL_NAMES)}) or a JSON table "
                             "(default servo)")
    parser.add_argument("--robots", default=None,
                        help="robot seeds, comma-separated (default 0): one physical robot each")
    parser.add_argument("--pairing", choices=PAIRINGS, default=None,
                        help="how case (c) pairs a correction with a state: same_tick (default, the thesis's log) "
                             "or reaction_delay (the state it answered, as case f)")
    parser.add_argument("--teacher", default=None, metavar="JSON",
                        help="scripted-teacher overrides (WalkTeacherConfig keys), e.g. '{\"task_pitch_gain\": -4}'")
    parser.add_argument("--every-n-ticks", type=int, default=None,
                        help=f"N of cases (b) and (c) (default {d.every_n_ticks})")
    parser.add_argument("--validation", action="store_true",
                        help="walk the cases on the validation seeds S+40000.. instead of the held-out evaluation "
                             "seeds (developing the pipeline; allowed with --preregistration)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


_DESIGN_OPTIONS = ("runs", "seed", "train_minutes", "max_seconds", "advice_seeds", "advice_seconds",
                   "session_seconds", "no_hold", "lwr_bandwidth", "cases", "uncertainty", "robots", "pairing",
                   "teacher", "every_n_ticks")


def _config_from_args(args: argparse.Namespace) -> ExperimentConfig | str:
    if args.preregistration is not None:
        given = [f"--{o.replace('_', '-')}" for o in _DESIGN_OPTIONS if getattr(args, o) is not None]
        if given:
            return f"--preregistration fixes the design; drop {', '.join(given)}"
        from tools.experiments.preregistration import PreregistrationError

        try:
            cfg = config_from_preregistration(args.preregistration, out=args.out, workers=args.workers,
                                              cluster=args.cluster)
            return replace(cfg, validation=bool(args.validation))
        except PreregistrationError as exc:
            return str(exc)
    d = ExperimentConfig()
    v = {o: (getattr(args, o) if getattr(args, o) is not None else None) for o in _DESIGN_OPTIONS}
    runs = d.runs if v["runs"] is None else v["runs"]
    train = d.train_minutes if v["train_minutes"] is None else v["train_minutes"]
    cap = d.max_seconds if v["max_seconds"] is None else v["max_seconds"]
    advice_seeds = d.advice_seeds if v["advice_seeds"] is None else v["advice_seeds"]
    advice_s = d.advice_seconds if v["advice_seconds"] is None else v["advice_seconds"]
    session_s = d.session_seconds if v["session_seconds"] is None else v["session_seconds"]
    bandwidth = d.lwr_bandwidth if v["lwr_bandwidth"] is None else v["lwr_bandwidth"]
    every_n = d.every_n_ticks if v["every_n_ticks"] is None else v["every_n_ticks"]
    teacher: dict[str, Any] = {}
    if v["teacher"] is not None:
        from teleop.teachers.walk_teacher import teacher_config_from_mapping

        try:
            teacher = json.loads(v["teacher"])
            if not isinstance(teacher, dict):
                return f"--teacher {v['teacher']!r}: a JSON object of WalkTeacherConfig keys"
            teacher_config_from_mapping(teacher, file="--teacher")
        except (ValueError, TypeError) as exc:
            return f"--teacher: {exc}"
    for name, ok in (("--runs", 1 <= runs <= SEED_RANGE), ("--every-n-ticks", every_n >= 1), ("--train-minutes", train > 0), ("--max-seconds", cap > 0),
                     ("--advice-seeds", advice_seeds >= 1), ("--advice-seconds", advice_s > 0),
                     ("--session-seconds", session_s > 0), ("--lwr-bandwidth", bandwidth > 0)):
        if not ok:
            return f"{name} is out of range"
    letters = "".join(CASES) if v["cases"] is None else v["cases"]
    cases = tuple(c for c in CASES if c in letters)
    if not cases or set(letters) - set(CASES):
        return f"--cases {letters!r}: choose letters from {''.join(CASES)}"
    try:
        world_arg = v["uncertainty"] or "servo"
        world = resolve_uncertainty(json.loads(world_arg) if world_arg.lstrip().startswith("{") else world_arg)
    except (ValueError, TypeError) as exc:
        return f"--uncertainty: {exc}"
    try:
        robots = (0,) if v["robots"] is None else tuple(int(x) for x in v["robots"].split(",") if x.strip())
    except ValueError:
        return f"--robots {v['robots']!r}: comma-separated integers"
    if not robots or min(robots) < 0:
        return f"--robots {v['robots']!r}: at least one robot seed >= 0"
    return ExperimentConfig(cases=cases, runs=runs, seed=d.seed if v["seed"] is None else v["seed"], out=args.out,
                            train_minutes=train, session_seconds=session_s, max_seconds=cap, workers=args.workers,
                            advice_seeds=advice_seeds, advice_seconds=advice_s, hold=not v["no_hold"],
                            lwr_bandwidth=bandwidth, cluster=args.cluster, world=world, robot_seeds=robots,
                            validation=bool(args.validation), pairing=v["pairing"] or d.pairing,
                            teacher=teacher, every_n_ticks=every_n)


def main(args: argparse.Namespace) -> int:
    cfg = _config_from_args(args)
    if isinstance(cfg, str):
        log.error("%s", cfg)
        return 2
    if cfg.preregistration is not None:
        log.info("design: %s (%s, commit %s)", cfg.preregistration["path"], cfg.preregistration["status"],
                 cfg.preregistration["commit"])
    try:
        cache = cache_from_args(args, cfg.out)
        runner = _runner(cfg, cache)
    except ValueError as exc:
        log.error("%s", exc)
        return 2
    result = run_command(runner, lambda r: run_experiment(cfg, r), lambda stop: partial_report(stop, cfg),
                         out=Path(cfg.out), as_json=args.json)
    if cache is not None:
        cache.write_use(cfg.out)
    if isinstance(result, int):
        return result
    header = ""
    if cfg.preregistration is not None:
        pr = cfg.preregistration
        header = f"design {pr['path']}: {pr['status'].upper()}, file commit {pr['commit']}\n"
    text = header + table_text(result["cases"], result["tests"], result.get("tests_paired"))
    for r, rb in result["robots"].items():
        text += f"\n\nrobot {r}\n" + table_text(rb["cases"], {}, rb["tests_paired"])
    print_report(text, result, as_json=args.json)
    if not args.json:
        print(f"plot: {result['plot']}")
    return 0
