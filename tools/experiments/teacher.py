"""``mrmc experiment teacher``: how far the scripted walk teacher gets the robot beyond its cycle alone.

    mrmc experiment teacher --runs 16 --seed 500 --variant task='{"space": "task"}' \\
        --variant ideal='{"reaction_delay_s": 0, "tremor_rad": 0, "lapse_rate_hz": 0}' --json

A learned correction policy can only be as good as the demonstrations it learns from. This
command measures what the teacher's live corrections are worth: the open-loop cycle and each
teacher variant (``WalkTeacherConfig`` overrides, checked like a teacher profile) walk the same
seeds (the same pushes, floor and motor spread), and each variant's distance is compared with
the open loop's seed by seed: mean paired difference, its standard error, wins and losses, and a
one-sided Wilcoxon signed-rank test (H1: the teacher walks farther). ``--uncertainty`` takes a
level name or a JSON table (``'{"level": "default", "push_impulse_ns": 0}'``) for both.

Outputs: the table on stderr (stdout without ``--json``), ``teacher_differences.png`` in
``--out`` (each seed's difference and the mean with a 95 % interval per variant).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from tools.experiments import significance
from tools.jobs import (
    Interrupted,
    JobRunner,
    add_runner_arguments,
    run_command,
    runner_from_args,
)
from tools.report import print_report

log = logging.getLogger("experiment.teacher")

OPEN_LOOP = "open loop"


def episode_job(job: dict[str, Any]) -> dict[str, Any]:
    """One episode: the open-loop cycle (``variant`` None) or a teaching session with overrides."""
    from robot_side.walk.cycle import load_cycle
    from sim_bridge.episodes import (
        engine_stand_pose_rad,
        open_loop_controller,
        run_episode,
    )
    from teleop.teachers.walk_teacher import teacher_config_from_mapping
    from tools.experiments.teaching_episode import run_teaching_session

    cycle = load_cycle(job["cycle"])
    seed, cap, uncertainty = int(job["seed"]), float(job["max_seconds"]), job["uncertainty"]
    if job["variant"] is None:
        posture = engine_stand_pose_rad()
        res = run_episode(open_loop_controller(cycle, start_posture_rad=posture), seed=seed, uncertainty=uncertainty,
                          max_seconds=cap, initial_posture_rad=posture)
        return {"key": job["key"], "distance_m": res.distance_m, "fell": res.fell, "intervening_share": 0.0}
    config = teacher_config_from_mapping(job["overrides"], file=f"--variant {job['variant']}")
    res = run_teaching_session(cycle, seed=seed, config=config, max_seconds=cap, uncertainty=uncertainty)
    summary = res.summary()
    return {"key": job["key"], "distance_m": res.distance_m, "fell": res.fell,
            "intervening_share": summary["intervening_ticks"] / max(1, summary["ticks"])}


def paired_difference(teacher_m: np.ndarray, open_m: np.ndarray) -> dict[str, Any]:
    """Seed-by-seed difference (teacher - open loop): mean, standard error, wins, one-sided Wilcoxon."""
    teacher = np.asarray(teacher_m, dtype=float)
    opened = np.asarray(open_m, dtype=float)
    # The shared paired test (keys: the seeds' positions), under this table's names.
    test = significance.paired_greater(dict(enumerate(teacher)), dict(enumerate(opened)))
    d = teacher - opened
    return {"mean_m": test["mean_difference_m"], "se_m": test["se_m"], "wins": test["wins"],
            "losses": test["losses"], "wilcoxon_p": test["p"], "significant": test["significant"],
            "per_seed_m": [float(x) for x in d]}


def _jobs(cycle: str, variants: dict[str, dict[str, Any]], seeds: list[int], max_seconds: float,
          uncertainty: Any) -> list[dict[str, Any]]:
    names: list[str | None] = [None, *variants]
    return [{"key": f"{name}:{s}", "variant": name, "overrides": variants.get(name, {}) if name else {},
             "seed": s, "cycle": cycle, "max_seconds": max_seconds, "uncertainty": uncertainty}
            for name in names for s in seeds]


def run_probe(*, cycle: str, variants: dict[str, dict[str, Any]], seeds: list[int], max_seconds: float,
              uncertainty: Any, workers: int = 1, out: Path | None = None,
              runner: JobRunner | None = None) -> dict[str, Any]:
    """The open loop and each variant on ``seeds``; ``runner`` (default: ``workers`` local processes) runs them."""
    if runner is None:
        with JobRunner(workers=workers) as own:
            return run_probe(cycle=cycle, variants=variants, seeds=seeds, max_seconds=max_seconds,
                             uncertainty=uncertainty, out=out, runner=own)
    t0 = time.monotonic()
    rows = runner.map(episode_job, _jobs(cycle, variants, seeds, max_seconds, uncertainty), "episodes")
    result = summarise(rows, cycle=cycle, variants=variants, seeds=seeds, max_seconds=max_seconds,
                       uncertainty=uncertainty)
    result["wall_s"] = time.monotonic() - t0
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        result["plot"] = str(difference_plot(result, out / "teacher_differences.png"))
        (out / "results.json").write_text(json.dumps(result, indent=1))
    return result


def _mean(values: Any) -> float:
    return float(np.mean(values)) if len(values) else float("nan")


def summarise(rows: list[dict[str, Any]], *, cycle: str, variants: dict[str, dict[str, Any]], seeds: list[int],
              max_seconds: float, uncertainty: Any) -> dict[str, Any]:
    """The table's numbers from the episodes in ``rows``; only seeds that every column walked count."""
    results = {r["key"]: r for r in rows}
    names: list[str | None] = [None, *variants]
    seeds = [s for s in seeds if all(f"{name}:{s}" in results for name in names)]

    def column(name: str | None) -> list[dict[str, Any]]:
        return [results[f"{name}:{s}"] for s in seeds]

    open_rows = column(None)
    open_m = np.array([r["distance_m"] for r in open_rows])
    out_variants: dict[str, Any] = {}
    for name, overrides in variants.items():
        rows = column(name)
        dist = np.array([r["distance_m"] for r in rows])
        out_variants[name] = {
            "overrides": overrides, "distances_m": dist.tolist(), "mean_m": _mean(dist),
            "fall_fraction": _mean([r["fell"] for r in rows]),
            "intervening_share": _mean([r["intervening_share"] for r in rows]),
            "difference_m": paired_difference(dist, open_m),
        }
    result: dict[str, Any] = {
        "cycle": cycle, "seeds": seeds, "max_seconds": max_seconds, "uncertainty": uncertainty,
        "open_loop": {"distances_m": open_m.tolist(), "mean_m": _mean(open_m),
                      "fall_fraction": _mean([r["fell"] for r in open_rows])},
        "variants": out_variants,
    }
    return result


def partial_report(stop: Interrupted, **settings: Any) -> tuple[str, dict[str, Any]]:
    """The table of the seeds every column finished before Ctrl-C."""
    result = summarise(stop.results("episodes"), **settings)
    return table_text(result), result


def difference_plot(result: dict[str, Any], path: Path) -> Path:
    """Each seed's teacher - open-loop difference (dots) and the mean with its 95 % interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(result["variants"])
    fig, ax = plt.subplots(figsize=(8, 1.2 + 0.6 * max(1, len(names))))
    for i, name in enumerate(names):
        d = result["variants"][name]["difference_m"]
        ax.scatter(d["per_seed_m"], np.full(len(d["per_seed_m"]), i), s=12, alpha=0.5, color="grey")
        half = 1.96 * d["se_m"] if not math.isnan(d["se_m"]) else 0.0
        ax.errorbar(d["mean_m"], i, xerr=half, fmt="o", color="black", capsize=4)
    ax.axvline(0.0, color="red", linewidth=1)
    ax.set_yticks(range(len(names)), names)
    ax.set_xlabel("distance walked: teacher - open loop, same seed (m)   [black: mean +- 95 %]")
    ax.set_title(f"{len(result['seeds'])} seeds, cap {result['max_seconds']:g} s, open loop mean "
                 f"{result['open_loop']['mean_m']:.2f} m", fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def table_text(result: dict[str, Any]) -> str:
    ol = result["open_loop"]
    lines = [(f"{'variant':<16} {'mean m':>7} {'falls':>6} {'interv.':>8} {'diff m':>8} {'+- SE':>6} "
              f"{'wins':>5} {'p':>7}"),
             f"{OPEN_LOOP:<16} {ol['mean_m']:7.2f} {ol['fall_fraction']:6.0%} {'':>8} {'':>8} {'':>6} {'':>5} {'':>7}"]
    for name, v in result["variants"].items():
        d = v["difference_m"]
        verdict = "" if d["significant"] else " (not significant)"
        lines.append(f"{name:<16} {v['mean_m']:7.2f} {v['fall_fraction']:6.0%} {v['intervening_share']:8.0%} "
                     f"{d['mean_m']:+8.2f} {d['se_m']:6.2f} {d['wins']:>2}/{len(result['seeds']):<2} "
                     f"{d['wilcoxon_p']:7.3f}{verdict}")
    return "\n".join(lines)


def _parse_variant(text: str) -> tuple[str, dict[str, Any]]:
    name, sep, table = text.partition("=")
    if not sep or not name.strip():
        raise ValueError(f"--variant {text!r}: expected NAME=JSON, e.g. task='{{\"space\": \"task\"}}'")
    try:
        overrides = json.loads(table) if table.strip() else {}
    except json.JSONDecodeError as exc:
        raise ValueError(f"--variant {name}: not a JSON table ({exc})") from exc
    if not isinstance(overrides, dict):
        raise ValueError(f"--variant {name}: expected a JSON object of WalkTeacherConfig fields")
    from teleop.teachers.walk_teacher import teacher_config_from_mapping

    teacher_config_from_mapping(overrides, file=f"--variant {name}")  # wrong keys fail here, before any run
    return name.strip(), overrides


def _parse_uncertainty(text: str) -> Any:
    from sim_bridge.walk_uncertainty import resolve_uncertainty

    value: Any = text
    if text.lstrip().startswith("{"):
        try:
            value = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"--uncertainty: not a JSON table ({exc})") from exc
    resolve_uncertainty(value)  # unknown levels and keys fail here
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "What the scripted walk teacher adds over its cycle alone, seed by seed."
    parser.add_argument("--cycle", default=None, help="walk cycle file (default: the shipped cycle)")
    parser.add_argument("--runs", type=int, default=16, help="seeds (default 16)")
    parser.add_argument("--seed", type=int, default=500, help="first seed (default 500)")
    parser.add_argument("--max-seconds", type=float, default=60.0, help="episode cap, simulated s (default 60)")
    parser.add_argument("--variant", action="append", default=[], metavar="NAME=JSON",
                        help="a teacher variant: WalkTeacherConfig overrides as JSON (repeatable; "
                             "default: one variant 'teacher' with the shipped settings)")
    parser.add_argument("--uncertainty", default="default", help="level name or JSON table (default 'default')")
    add_runner_arguments(parser)
    parser.add_argument("--out", default=None, help="folder for the plot and results.json")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    from robot_side.walk.cycle import default_cycle_path

    if args.runs < 1 or not args.max_seconds > 0:
        log.error("--runs must be >= 1 and --max-seconds > 0")
        return 2
    try:
        variants = dict(_parse_variant(v) for v in args.variant) or {"teacher": {}}
        uncertainty = _parse_uncertainty(args.uncertainty)
    except ValueError as exc:
        log.error("%s", exc)
        return 2
    cycle = str(args.cycle or default_cycle_path())
    if not Path(cycle).is_file():
        log.error("--cycle %s: no such file", cycle)
        return 2
    try:
        runner = runner_from_args(args)
    except ValueError as exc:
        log.error("%s", exc)
        return 2
    out = None if args.out is None else Path(args.out)
    settings = {"cycle": cycle, "variants": variants, "seeds": list(range(args.seed, args.seed + args.runs)),
                "max_seconds": args.max_seconds, "uncertainty": uncertainty}
    result = run_command(runner, lambda r: run_probe(**settings, out=out, runner=r),
                         lambda stop: partial_report(stop, **settings), out=out, as_json=args.json)
    if isinstance(result, int):
        return result
    print_report(table_text(result), result, as_json=args.json)
    if not args.json and "plot" in result:
        print(f"plot: {result['plot']}")
    return 0
