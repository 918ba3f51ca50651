"""``mrmc experiment dribble``: thesis table 5.1, the Model vs M+C on the ball dribbling task.

Three obstacle cases after thesis 5.7 / fig. 5.8 on the 6 x 4 m field (x to the opponent
goal, y to the left; SPL 2010 geometry: centre circle radius 0.6 m, penalty mark 1.8 m from
the goal line, penalty box 2.2 m wide). The robot starts at (-2.0, 0) facing the opponent goal
and the ball lies at (-0.4, 0), 3.4 m from the goal (within the strong shoot's reach):

- **case1**: two robots on the periphery of the centre circle, (0.5, +-0.34), leaving a
  narrow (0.38 m) but passable corridor on the shot line, and a third at the intersection
  of the penalty mark's x and the penalty box's left corner, (1.2, 1.1). The model finds
  the corridor too narrow and dribbles around; a direct shot through it is possible.
- **case2**: a direct shot is blocked by a robot at (0.4, 0); the other two stand
  asymmetrically, one near on the right (0.5, -0.8), one farther on the left (1.6, 0.75):
  dribbling left, then shooting, is the good plan.
- **case3**: as case 2 but symmetric, (1.4, +-0.8): neither first direction is better; the
  teacher asks for "left, then shoot" to create a bias (the model's fig. 5.5 breaks ties to
  the right).

Procedure: a training session (thesis 5.6.1) in which the scripted teacher of
:mod:`teleop.teachers.dribble_teacher` (privileged: true obstacles) watches M+C run on
``--train-trials`` trials per case and corrects wrong decisions at both levels, building
one common correction database (as the thesis's 42 + 21 points from all three cases); then
evaluation on held-out seeds: ``--trials`` trials per case of the Model alone and of M+C
with that database. Each trial's metric is the simulated time to score; failures (out,
missed, own goal, timeout) are counted by kind and, as in table 5.1, left out of the time
means. The difference in time to score is tested with a one-sided Mann-Whitney U test
(H1: M takes longer) on the scoring trials; success rates with Fisher's exact test.
The teacher is fallible (``--teacher-mistakes``, default 0.05: that fraction of the needed
corrections is missed or wrong, and a fifth of it of the right decisions gets a spurious
correction), and its wrong corrections are stored like the right ones.

Progress goes to stderr; ``--json`` prints one JSON object on stdout; ``--out DIR`` writes
the database, ``dribble_times.png`` (mean time to score per case), ``dribble_failures.png``
and ``dribble_paths.png`` (ball paths like fig. 5.9), and ``dribble_results.json``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.tasks.field_setups import CASES, DribbleCase
from tools.experiments import significance
from tools.jobs import (
    Interrupted,
    JobRunner,
    add_runner_arguments,
    run_command,
    runner_from_args,
)
from tools.progress import progress
from tools.report import print_report

log = logging.getLogger(__name__)


CONDITIONS = ("m", "mc")


def _seed(base: int, case_index: int, trial: int, *, training: bool) -> int:
    # Training and evaluation seeds never overlap (held-out evaluation).
    return base * 1_000_000 + (500_000 if training else 0) + case_index * 10_000 + trial


def _episode(case: DribbleCase, seed: int, decider: Any, *, uncertainty: str, timeout_s: float,
             teacher: Any = None, corrections: Any = None) -> Any:
    from robot_side.tasks.dribble.behaviour import run_episode
    from sim_bridge.field.world import FieldWorld

    with FieldWorld(seed=seed, uncertainty=uncertainty, obstacles=case.obstacles, robot_pose=case.robot_pose,
                    ball_xy_m=case.ball_xy_m) as world:
        if teacher is not None:
            teacher.watch = world.truth  # the teacher sees this field as a person standing there would
        return run_episode(world, decider, teacher=teacher, corrections=corrections, timeout_s=timeout_s)


# Per worker process: the correction database of one training session (``stamp``), opened once.
_CORRECTIONS: dict[str, Any] = {}


def evaluate_job(job: dict[str, Any]) -> Any:
    """One evaluation episode: the Model alone (``condition`` "m") or M+C with the session's database."""
    from robot_side.tasks.dribble.correction import DribbleCorrections
    from robot_side.tasks.dribble.reuse import DribbleMC

    corr = None
    if job["condition"] == "mc":
        key = f"{job['database']}@{job['stamp']}"
        if key not in _CORRECTIONS:
            for old in list(_CORRECTIONS):
                _CORRECTIONS.pop(old).close()
            _CORRECTIONS[key] = DribbleCorrections.open(job["database"], readonly=True)
        corr = _CORRECTIONS[key]
    return _episode(CASES[job["case"]], job["seed"], DribbleMC(corrections=corr), uncertainty=job["uncertainty"],
                    timeout_s=job["timeout_s"])


def _summary(results: list[Any]) -> dict[str, Any]:
    from robot_side.tasks.dribble.behaviour import FAILURE_KINDS

    times = [r.time_s for r in results if r.scored]
    n_dec = [len(r.decisions) for r in results if r.scored]
    shoots = [sum(1 for d in r.decisions if d.action == 0) for r in results if r.scored]
    return {
        "trials": len(results),
        "scored": len(times),
        "failures": {k: sum(1 for r in results if r.outcome == k) for k in FAILURE_KINDS},
        "time_s": {
            "mean": float(np.mean(times)) if times else None,
            "std": float(np.std(times, ddof=1)) if len(times) > 1 else None,
            "median": float(np.median(times)) if times else None,
            "values": [round(t, 2) for t in times],
        },
        "decisions_mean": float(np.mean(n_dec)) if n_dec else None,
        "dribbles_mean": float(np.mean(np.subtract(n_dec, shoots))) if n_dec else None,
        "corrected_decisions": sum(1 for r in results for d in r.decisions
                                   if d.action_source == "correction" or d.direction_source == "correction"),
        "decisions": sum(len(r.decisions) for r in results),
        "collision_trials": sum(1 for r in results if r.collisions),
        "outcomes": [r.outcome for r in results],
    }


def _tests(m: dict[str, Any], mc: dict[str, Any], alpha: float) -> dict[str, Any]:
    tm, tc = m["time_s"]["values"], mc["time_s"]["values"]
    out: dict[str, Any] = {"alpha": alpha}
    if len(tm) >= 2 and len(tc) >= 2:
        u = significance.mann_whitney_greater(tm, tc, alpha=alpha)
        w = significance.welch_greater(tm, tc, alpha=alpha)
        out.update(time_mannwhitney_u=u["u"], time_p=u["p"], time_welch_t=w["t"], time_welch_p=w["p"],
                   time_significant=u["significant"], mean_difference_s=float(np.mean(tm) - np.mean(tc)))
    else:
        out.update(time_mannwhitney_u=None, time_p=None, time_welch_t=None, time_welch_p=None,
                   time_significant=False, mean_difference_s=None)
    fisher = significance.fisher_two_sided(m["scored"], m["trials"], mc["scored"], mc["trials"], alpha=alpha)
    out["success_fisher_p"] = fisher["p"]
    out["success_significant"] = fisher["significant"]
    return out


def summarise_cases(episodes: dict[str, dict[str, list[Any]]], alpha: float) -> dict[str, Any]:
    """Per case: M's and M+C's summaries and the tests between them."""
    results: dict[str, Any] = {}
    for name, by_condition in episodes.items():
        m, mc = _summary(by_condition["m"]), _summary(by_condition["mc"])
        results[name] = {"description": CASES[name].description, "m": m, "mc": mc, "test": _tests(m, mc, alpha)}
    return results


def partial_report(stop: Interrupted, *, trials: int, uncertainty: str,
                   alpha: float = significance.ALPHA) -> tuple[str, dict[str, Any]]:
    """The table of the evaluation episodes finished before Ctrl-C."""
    episodes: dict[str, dict[str, list[Any]]] = {}
    for job, episode in stop.finished.get("evaluation (M, M+C)", []):
        episodes.setdefault(job["case"], {k: [] for k in CONDITIONS})[job["condition"]].append(episode)
    obj = {"experiment": "dribble", "config": {"trials": trials, "uncertainty": uncertainty},
           "database": {"action": "?", "direction": "?"}, "cases": summarise_cases(episodes, alpha)}
    return table_text(obj), obj


def run_experiment(*, trials: int = 100, train_trials: int = 200, seed: int = 0, uncertainty: str = "low",
                   teacher_mistakes: float = 0.05, timeout_s: float = 300.0, alpha: float = significance.ALPHA,
                   out_dir: Path | None = None, cases: tuple[str, ...] = tuple(CASES),
                   keep_paths: int = 5, runner: JobRunner | None = None,
                   ) -> tuple[dict[str, Any], dict[str, dict[str, list[Any]]]]:
    """(the JSON object, the episodes by case and condition); ``runner`` runs the evaluation episodes."""
    if runner is None:
        with JobRunner() as own:
            return run_experiment(trials=trials, train_trials=train_trials, seed=seed, uncertainty=uncertainty,
                                  teacher_mistakes=teacher_mistakes, timeout_s=timeout_s, alpha=alpha,
                                  out_dir=out_dir, cases=cases, keep_paths=keep_paths, runner=own)
    from robot_side.tasks.databases import DRIBBLE_CORRECTION_FILE, LEGACY_NAMES
    from robot_side.tasks.dribble.correction import DribbleCorrections
    from robot_side.tasks.dribble.reuse import DribbleMC
    from teleop.teachers.dribble_teacher import ScriptedDribbleTeacher, TeacherConfig

    wall0 = time.perf_counter()
    tmp = None
    if out_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="mrmc-dribble-")
        db_dir = Path(tmp.name)
    else:
        db_dir = out_dir
        db_dir.mkdir(parents=True, exist_ok=True)
    db_path = db_dir / DRIBBLE_CORRECTION_FILE
    stamp = f"{db_path.resolve()}@{time.time_ns()}"
    for old in (db_path, db_path.with_name(LEGACY_NAMES[db_path.name])):
        old.unlink(missing_ok=True)  # each run trains its own session from scratch
    chosen = [CASES[c] for c in cases]
    training: dict[str, Any] = {}
    episodes: dict[str, dict[str, list[Any]]] = {c.name: {k: [] for k in CONDITIONS} for c in chosen}
    try:
        with DribbleCorrections.open(db_path, session=f"train-seed{seed}") as corr:
            teacher = ScriptedDribbleTeacher(TeacherConfig(mistake_rate=teacher_mistakes), seed=seed)
            mc_train = DribbleMC(corrections=corr)
            # Interleave the cases so the common database grows from all three at once.
            per_case = {c.name: [] for c in chosen}
            with progress(train_trials * len(chosen), "training (teacher)") as bar:
                for i in range(train_trials):
                    for ci, case in enumerate(chosen):
                        r = _episode(case, _seed(seed, ci, i, training=True), mc_train, uncertainty=uncertainty,
                                     timeout_s=timeout_s, teacher=teacher, corrections=corr)
                        per_case[case.name].append(r)
                        bar.update()
            for name, rs in per_case.items():
                training[name] = {"trials": len(rs), "corrections": sum(r.corrections for r in rs),
                                  "scored": sum(1 for r in rs if r.scored)}
            counts = corr.counts()
        # Held-out evaluation, M and M+C on the same seeds, wherever the runner runs.
        jobs = [{"case": case.name, "condition": cond, "seed": _seed(seed, ci, i, training=False),
                 "database": str(db_path), "stamp": stamp, "uncertainty": uncertainty, "timeout_s": timeout_s}
                for ci, case in enumerate(chosen) for i in range(trials) for cond in CONDITIONS]
        for job, episode in zip(jobs, runner.map(evaluate_job, jobs, "evaluation (M, M+C)")):
            episodes[job["case"]][job["condition"]].append(episode)
    finally:
        if tmp is not None:
            tmp.cleanup()
    results = summarise_cases(episodes, alpha)
    obj: dict[str, Any] = {
        "experiment": "dribble",
        "thesis": "table 5.1",
        "config": {"trials": trials, "train_trials": train_trials, "seed": seed, "uncertainty": uncertainty,
                   "teacher_mistakes": teacher_mistakes, "timeout_s": timeout_s, "alpha": alpha,
                   "gamma": 0.5, "k": 5.0, "tau": 0.9, "cases": list(cases)},
        "database": {"action": counts["action"], "direction": counts["direction"],
                     "path": str(db_path) if out_dir is not None else None},
        "training": training,
        "cases": results,
        "mc_faster_everywhere": all(
            (results[c]["m"]["time_s"]["mean"] or 0) > (results[c]["mc"]["time_s"]["mean"] or math.inf)
            for c in results),
        "wall_s": round(time.perf_counter() - wall0, 2),
        "plots": [],
    }
    del keep_paths
    return obj, episodes


def table_text(obj: dict[str, Any]) -> str:
    """Table 5.1 as text: per case and condition, time to score and failures."""
    def fmt(v: float | None, w: int = 6) -> str:
        return f"{v:{w}.1f}" if v is not None else " " * (w - 1) + "-"

    lines = [(f"dribbling, {obj['config']['trials']} trials per case and condition, uncertainty "
              f"{obj['config']['uncertainty']}; database: {obj['database']['action']} action + "
              f"{obj['database']['direction']} direction corrections"),
             (f"{'case':<6} {'cond':<4} {'scored':>7} {'mean s':>7} {'sd':>6} {'median':>7} {'out':>4} {'miss':>5} "
              f"{'own':>4} {'t/o':>4} {'dribbles':>8}   test (M > M+C)")]
    for name, r in obj["cases"].items():
        for cond in CONDITIONS:
            s = r[cond]
            f = s["failures"]
            t = r["test"]
            extra = ""
            if cond == "mc":
                if t["time_p"] is not None:
                    extra = (f"U={t['time_mannwhitney_u']:.0f} p={t['time_p']:.2g}"
                             f"{'' if t['time_significant'] else ' (not significant)'}; success Fisher p={t['success_fisher_p']:.2g}")
                else:
                    extra = "too few scoring trials to test"
            lines.append(f"{name:<6} {'M+C' if cond == 'mc' else 'M':<4} {s['scored']:>3}/{s['trials']:<3} "
                         f"{fmt(s['time_s']['mean'], 7)} {fmt(s['time_s']['std'])} {fmt(s['time_s']['median'], 7)} "
                         f"{f['out']:>4} {f['missed']:>5} {f['own_goal']:>4} {f['timeout']:>4} "
                         f"{fmt(s['dribbles_mean'], 8)}   {extra}")
    return "\n".join(lines)


def write_plots(obj: dict[str, Any], episodes: dict[str, dict[str, list[Any]]], out_dir: Path,
                *, paths_per_condition: int = 5) -> list[str]:
    """Bar charts of time to score and failures per case, and fig. 5.9-like ball paths."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    from robot_side.link.field_geometry import FIELD_LENGTH_M, FIELD_WIDTH_M, GOAL_WIDTH_M
    from robot_side.tasks.dribble.behaviour import FAILURE_KINDS

    out_dir.mkdir(parents=True, exist_ok=True)
    names = list(obj["cases"])
    x = np.arange(len(names))
    written = []

    fig = Figure(figsize=(6.5, 4.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for k, (cond, label) in enumerate((("m", "Model"), ("mc", "Model+Correction"))):
        means = [obj["cases"][n][cond]["time_s"]["mean"] or 0.0 for n in names]
        sds = [obj["cases"][n][cond]["time_s"]["std"] or 0.0 for n in names]
        ax.bar(x + (k - 0.5) * 0.38, means, 0.38, yerr=sds, capsize=4, label=label)
    top = ax.get_ylim()[1]
    ax.set_ylim(top=top * 1.12)
    for i, n in enumerate(names):
        p = obj["cases"][n]["test"]["time_p"]
        if p is not None:
            ax.text(i, top * 1.04, f"Mann-Whitney p={p:.2g}", ha="center", fontsize=8)
    ax.set_xticks(x, [n.replace("case", "Case ") for n in names])
    ax.set_ylabel("time to score (s, scoring trials)")
    ax.set_title("Ball dribbling: Model vs M+C (cf. table 5.1)")
    ax.legend(loc="lower right", fontsize=8)
    path = out_dir / "dribble_times.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    written.append(str(path))

    fig = Figure(figsize=(7.0, 4.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    labels = []
    for i, n in enumerate(names):
        for k, cond in enumerate(CONDITIONS):
            bottom = 0
            for j, kind in enumerate(FAILURE_KINDS):
                v = obj["cases"][n][cond]["failures"][kind]
                ax.bar(2.5 * i + k, v, 0.8, bottom=bottom, color=f"C{j + 2}",
                       label=kind if (i == 0 and k == 0) else None)
                bottom += v
            labels.append((2.5 * i + k, f"{n[-1]} {'M+C' if cond == 'mc' else 'M'}"))
    ax.set_xticks([p for p, _ in labels], [t for _, t in labels])
    ax.set_ylabel("failed trials")
    ax.set_title("Failures by kind (case, condition)")
    ax.legend(fontsize=8)
    path = out_dir / "dribble_failures.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    written.append(str(path))

    fig = Figure(figsize=(9.0, 3.2 * len(names)))
    FigureCanvasAgg(fig)
    hl, hw = FIELD_LENGTH_M / 2, FIELD_WIDTH_M / 2
    for i, n in enumerate(names):
        case = CASES[n]
        for k, cond in enumerate(CONDITIONS):
            ax = fig.add_subplot(len(names), 2, 2 * i + k + 1)
            ax.add_patch(Rectangle((-hl, -hw), 2 * hl, 2 * hw, fill=False, color="0.5"))
            ax.plot([hl, hl], [-GOAL_WIDTH_M / 2, GOAL_WIDTH_M / 2], color="gold", lw=4)
            for o in case.obstacles:
                ax.add_patch(Rectangle((o.x_m - o.size_x_m / 2, o.y_m - o.size_y_m / 2), o.size_x_m, o.size_y_m,
                                       color="0.3"))
            for t, ep in enumerate(episodes[n][cond][:paths_per_condition]):
                for d in ep.decisions:
                    (x0, y0), (x1, y1) = d.ball_before_xy_m, d.ball_after_xy_m
                    ax.plot([x0, x1], [y0, y1], color=f"C{t}", lw=1.6 if d.action == 0 else 1.0,
                            ls="-" if d.action == 0 else "--")
            ax.set_xlim(-hl - 0.2, hl + 0.5)
            ax.set_ylim(-hw - 0.2, hw + 0.2)
            ax.set_aspect("equal")
            ax.set_xlabel("x along the field (m)", fontsize=7)
            ax.set_ylabel("y (m)", fontsize=7)
            ax.tick_params(labelsize=7)
            ax.set_title(f"{n.replace('case', 'Case ')}: {'Model+Correction' if cond == 'mc' else 'Model'}"
                         " (dashed dribble, solid shoot)", fontsize=8)
    path = out_dir / "dribble_paths.png"
    fig.savefig(path, dpi=100, bbox_inches="tight")
    written.append(str(path))
    return written


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trials", type=int, default=100, help="evaluation trials per case and condition (M, M+C)")
    parser.add_argument("--train-trials", type=int, default=None,
                        help="teacher training trials per case (default: twice --trials)")
    parser.add_argument("--seed", type=int, default=0, help="base seed (training and evaluation seeds derive from it)")
    parser.add_argument("--out", type=Path, default=None, help="folder for the database, PNG plots and JSON")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--uncertainty", default="low", help="field uncertainty level (thesis 7.3; default low)")
    parser.add_argument("--teacher-mistakes", type=float, default=0.05,
                        help="fraction of needed corrections the teacher gets wrong (spurious corrections: a fifth of it)")
    parser.add_argument("--timeout-s", type=float, default=300.0, help="simulated time budget per trial")
    parser.add_argument("--case", action="append", choices=sorted(CASES), help="run only this case (repeatable)")
    add_runner_arguments(parser)


def main(args: argparse.Namespace) -> int:
    from sim_bridge.field.uncertainty_levels import uncertainty_level

    if args.trials < 1 or (args.train_trials is not None and args.train_trials < 0):
        print("mrmc experiment dribble: --trials must be >= 1 and --train-trials >= 0", file=sys.stderr)
        return 2
    if not 0.0 <= args.teacher_mistakes <= 1.0:
        print("mrmc experiment dribble: --teacher-mistakes must be in [0, 1]", file=sys.stderr)
        return 2
    try:
        uncertainty_level(args.uncertainty)
    except ValueError as exc:
        print(f"mrmc experiment dribble: {exc}", file=sys.stderr)
        return 2
    try:
        runner = runner_from_args(args)
    except ValueError as exc:
        print(f"mrmc experiment dribble: {exc}", file=sys.stderr)
        return 2
    train = 2 * args.trials if args.train_trials is None else args.train_trials
    ran = run_command(
        runner, lambda r: run_experiment(trials=args.trials, train_trials=train, seed=args.seed,
                                         uncertainty=args.uncertainty, teacher_mistakes=args.teacher_mistakes,
                                         timeout_s=args.timeout_s, out_dir=args.out,
                                         cases=tuple(args.case) if args.case else tuple(CASES), runner=r),
        lambda stop: partial_report(stop, trials=args.trials, uncertainty=args.uncertainty),
        out=args.out, as_json=args.json)
    if isinstance(ran, int):
        return ran
    obj, episodes = ran
    if args.out is not None:
        obj["plots"] = write_plots(obj, episodes, args.out)
        (args.out / "dribble_results.json").write_text(json.dumps(obj, indent=1))
    print_report(table_text(obj), obj, as_json=args.json)
    return 0
