"""``mrmc experiment obstacle``: thesis table 6.1, figure 7.4 and table 7.1 on the simulated field.

1. *Training* (fig. 3.3): the scripted teacher (privileged: true obstacles, a grid planner)
   trains each M+C variant in its own databases: low, medium and high M+C (corrections at
   that resolution only) and one multi-resolution session whose correction databases and
   elaboration database serve MRM+C and whose elaboration database alone serves MRTE.
   Training runs ``--train-trials`` trials per configuration of fig. 7.3 (half fixed, half
   distorted; ``--train-all-configs`` adds table 6.1's obstacle cases), the configurations
   taking turns, after a watching-only pass over each configuration at each uncertainty
   level; ``--train-uncertainty all`` (default) cycles the trials through the five levels.
   The training session (teacher seed, trials) comes from ``--seed``: the paired intervals
   below measure evaluation noise for that one session, not the spread between sessions.
2. *Figure 7.4 / table 7.1* (thesis 7.3): the eight methods at each uncertainty level on the two
   configurations of fig. 7.3, ``--trials`` fixed and ``--trials`` randomly distorted
   (obstacles moved by up to 0.2 m) per configuration. Every method meets the same seeds
   (paired trials), so differences are tested on paired outcomes.
3. *Table 6.1*: low, high and MRM+C on the empty field, one obstacle, three obstacles at
   ``--table61-uncertainty``.
4. *Cost per decision* at each resolution: f_state + model + correction reuse (+ the
   elaboration look-up where a finer level exists) over the finest states the MRM+C runs
   met, median microseconds (wall clock of this machine, one process).

With ``--json`` exactly one JSON object goes to stdout; progress, tables and logs to stderr.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from collections import Counter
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

log = logging.getLogger(__name__)

LEVELS_ALL = ("none", "low", "medium", "moderate", "heavy")
TABLE_6_1_METHODS = ("low_m", "high_m", "mrmc")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trials", type=int, default=5,
                        help="trials per configuration and obstacle kind (fixed / distorted); thesis: 5")
    parser.add_argument("--uncertainty", default="all", help="an uncertainty level of thesis 7.3, or 'all'")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first trial (default 0)")
    parser.add_argument("--out", type=Path, default=Path("experiment_obstacle_out"),
                        help="folder for databases, results.json and plots")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--train-trials", type=int, default=30, help="training trials per configuration")
    parser.add_argument("--train-all-configs", action="store_true",
                        help="train also on table 6.1's one-obstacle and three-obstacle cases")
    parser.add_argument("--train-uncertainty", default="all",
                        help="uncertainty level during training, or 'all' (trials cycle through the five)")
    parser.add_argument("--mistake-rate", type=float, default=0.05, help="scripted teacher's wrong-button rate")
    parser.add_argument("--table61-uncertainty", default="low", help="uncertainty level for table 6.1")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    add_runner_arguments(parser)


def _trial_seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0])


def _setup(config: str, distorted: bool, seed: int):
    """(obstacles, start pose) of one trial, drawn from its own seed."""
    from robot_side.tasks.field_setups import OBSTACLE_CONFIGS
    from robot_side.tasks.obstacle.behaviour import start_pose
    from sim_bridge.field.world import distort_obstacles

    rng = np.random.default_rng(seed)
    obstacles = OBSTACLE_CONFIGS[config]
    if distorted and obstacles:
        obstacles = distort_obstacles(obstacles, rng, max_shift_m=0.2)
    return tuple(obstacles), start_pose(rng)


def _run(controller, *, config: str, distorted: bool, seed: int, uncertainty: str, teacher=None,
         session: str = ""):
    from robot_side.tasks.obstacle.behaviour import run_trial
    from sim_bridge.field.world import FieldWorld

    obstacles, pose = _setup(config, distorted, seed)
    with FieldWorld(seed=seed, uncertainty=uncertainty, obstacles=obstacles, robot_pose=pose) as world:
        if teacher is not None:
            # The teacher sees this field as a person standing there would.
            teacher.watch = world.truth
            teacher.field_view = field_view(world)
        return run_trial(world, controller, teacher=teacher, session=session)


def scripted_teacher(config=None, *, seed: int = 0):
    """The scripted obstacle teacher (teleop.teachers.obstacle_teacher) handed the robot's
    algorithms it simulates (the resolutions and models of robot_side.tasks.obstacle); its
    view of a field is set per trial (``_run``)."""
    from robot_side.tasks.obstacle import resolutions
    from robot_side.tasks.obstacle.models import model_for
    from teleop.teachers.obstacle_teacher import RobotAlgorithms, ScriptedObstacleTeacher, TeacherConfig

    return ScriptedObstacleTeacher(config or TeacherConfig(), robot=RobotAlgorithms(resolutions, model_for), seed=seed)


def field_view(world):
    """What the robot would perceive standing at a pose on ``world``'s field, without noise:
    the scripted teacher's knowledge of the field (its look-alike situations). It reads the
    world's noiseless sonar from that pose and draws nothing from the world's random streams,
    so the trial itself is unchanged."""
    from robot_side.link.field_geometry import goal_distance_m, goal_flags
    from robot_side.link.task_wire import FreeSpace, Perception

    def view(pose):
        fs = FreeSpace(distances_m=world.sonar(pose), goal_flags=goal_flags(pose), goal_distance_m=goal_distance_m(pose))
        return Perception(free_space=fs, believed_pose=pose, ball_relative=None)
    return view


def _training_level(uncertainty: str, i: int) -> str:
    """The uncertainty level of training trial ``i``: ``"all"`` cycles through the five levels
    (so the databases meet the states that each level's noise produces), else the level."""
    return LEVELS_ALL[i % len(LEVELS_ALL)] if uncertainty == "all" else uncertainty


TRAINED_KEYS = ("low_mc", "med_mc", "high_mc", "mrmc")


def train_job(job: dict[str, Any]) -> dict[str, Any]:
    """One fig. 3.3 training session into its own databases (``job["key"]``'s folder)."""
    from robot_side.tasks.obstacle.arbitrator import ObstacleDatabases, ObstacleMRMC
    from teleop.teachers.obstacle_teacher import TeacherConfig

    key, folder, configs = job["key"], Path(job["folder"]), tuple(job["configs"])
    seed, uncertainty, trials_per_config = job["seed"], job["uncertainty"], job["trials_per_config"]
    for f in folder.glob("*.mrmcdemo"):
        f.unlink()  # a fresh session each run: the files are append-only
    teacher = scripted_teacher(TeacherConfig(mistake_rate=job["mistake_rate"]),
                               seed=_trial_seed(seed, 77, TRAINED_KEYS.index(key)))
    outcomes: Counter = Counter()
    with ObstacleDatabases(folder) as dbs:
        controller = ObstacleMRMC(key, dbs)
        # First the teacher watches each configuration at each uncertainty level (no feedback).
        teacher.watching_only = True
        for c_i, cfg in enumerate(configs):
            for i in range(min(len(LEVELS_ALL), trials_per_config)):
                _run(controller, config=cfg, distorted=bool(i % 2), seed=_trial_seed(seed, 2000 + c_i, i),
                     uncertainty=_training_level(uncertainty, i), teacher=teacher, session=f"watch-{key}-{cfg}-{i}")
        teacher.watching_only = False
        # Configurations take turns (a session meets them all, not one after another).
        for i in range(trials_per_config):
            for c_i, cfg in enumerate(configs):
                r = _run(controller, config=cfg, distorted=bool(i % 2), seed=_trial_seed(seed, 1000 + c_i, i),
                         uncertainty=_training_level(uncertainty, i), teacher=teacher,
                         session=f"train-{key}-{cfg}-{i}")
                outcomes[r.outcome] += 1
        return {"databases": dbs.counts(), "teacher": dict(teacher.interventions), "outcomes": dict(outcomes),
                "folder": str(folder)}


def train(out: Path, *, configs: tuple[str, ...], trials_per_config: int, uncertainty: str, mistake_rate: float,
          seed: int, runner: JobRunner) -> dict[str, Any]:
    """Fig. 3.3 sessions for low_mc, med_mc, high_mc and the shared MRTE/MRM+C databases, one job each."""
    jobs = [{"key": key, "folder": str(out / "databases" / key), "configs": list(configs), "seed": seed,
             "uncertainty": uncertainty, "trials_per_config": trials_per_config, "mistake_rate": mistake_rate}
            for key in TRAINED_KEYS]
    return dict(zip(TRAINED_KEYS, runner.map(train_job, jobs, "training")))


# Per worker process: the databases each trial's controller reads, opened once per training
# session (``stamp``), so a long-lived cluster worker never reads an older session's files.
_DATABASES: dict[tuple[str, str], Any] = {}


def _controller(mode: str, folder: str | None, stamp: str):
    from robot_side.tasks.obstacle.arbitrator import ObstacleDatabases, ObstacleMRMC

    if folder is None:
        return ObstacleMRMC(mode, None)
    if (folder, stamp) not in _DATABASES:
        for old in [k for k in _DATABASES if k[0] == folder]:
            _DATABASES.pop(old).close()
        _DATABASES[(folder, stamp)] = ObstacleDatabases(folder, readonly=True)
    return ObstacleMRMC(mode, _DATABASES[(folder, stamp)])


def trial_job(job: dict[str, Any]) -> dict[str, Any]:
    """One evaluation trial of one method (fig. 3.4), as a plain dict."""
    ctl = _controller(job["mode"], job["folder"], job["stamp"])
    r = _run(ctl, config=job["config"], distorted=job["distorted"], seed=job["seed"], uncertainty=job["uncertainty"])
    return {"mode": job["mode"], "success": r.success, "outcome": r.outcome, "time_s": r.time_s,
            "actions": dict(r.actions), "decide_us": list(r.decide_us),
            "finest_states": list(r.finest_states) if job.get("keep_states") else []}


def _paired_diff(a: list[bool], b: list[bool]) -> dict[str, float]:
    """Mean paired difference a - b of success (same seeds) with a normal 95 % interval."""
    d = significance.paired_mean_difference(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))
    return {"diff": d["mean"], "ci95": d["ci95"], "n": d["n"], "significant": d["significant"]}


def decision_costs(out: Path, finest_states: list[np.ndarray], *, repeats: int = 3) -> dict[str, Any]:
    """Median microseconds per decision at each resolution: model alone, and model + reuse."""
    from robot_side.tasks.obstacle import resolutions as R
    from robot_side.tasks.obstacle.arbitrator import ObstacleDatabases
    from robot_side.tasks.obstacle.models import model_for

    clock = time.perf_counter_ns
    result: dict[str, Any] = {}
    with ObstacleDatabases(out / "databases" / "mrmc", readonly=True) as dbs:
        for level in (R.LOW, R.MEDIUM, R.HIGH):
            fs, model = R.f_state(level), model_for(level)
            corr, elab = dbs.policies(level)
            t_model, t_full = [], []
            for _ in range(repeats):
                for z in finest_states:
                    t0 = clock()
                    model.pi_model(fs(z))
                    t1 = clock()
                    s = fs(z)
                    a = corr.correction(s) if corr is not None else None
                    if a is None and elab is not None and level < R.HIGH:
                        elab.correction(z)
                    if a is None:
                        model.pi_model(s)
                    t2 = clock()
                    t_model.append((t1 - t0) / 1e3)
                    t_full.append((t2 - t1) / 1e3)
            name = R.RESOLUTION_NAMES[level]
            result[name] = float(np.median(t_full))
            result[f"{name}_model_only"] = float(np.median(t_model))
            result[f"{name}_db_size"] = 0 if corr is None else int(corr.states.shape[0])
    return result


def _check(args: argparse.Namespace) -> tuple[str, ...]:
    """The evaluation's uncertainty levels; ValueError naming a bad argument."""
    from sim_bridge.field.uncertainty_levels import uncertainty_level

    levels = LEVELS_ALL if args.uncertainty == "all" else (uncertainty_level(args.uncertainty).name,)
    if args.train_uncertainty != "all":
        uncertainty_level(args.train_uncertainty)
    uncertainty_level(args.table61_uncertainty)
    if args.trials < 1 or args.train_trials < 0:
        raise ValueError("--trials must be >= 1 and --train-trials >= 0")
    return levels


def _train_configs(args: argparse.Namespace) -> tuple[str, ...]:
    from robot_side.tasks.field_setups import FIGURE_7_4_CONFIGS, TABLE_6_1_CONFIGS

    # Thesis 7.3 trains the system for the task it is then evaluated on: training meets the
    # two configurations of fig. 7.3 (fixed and distorted), so that the databases cover the
    # states met in evaluation; --train-all-configs adds table 6.1's obstacle cases.
    return FIGURE_7_4_CONFIGS + (
        tuple(c for c in TABLE_6_1_CONFIGS if c != "empty") if args.train_all_configs else ())


def run_experiment(args: argparse.Namespace, runner: JobRunner | None = None) -> dict[str, Any]:
    """Training, figure 7.4 / table 7.1, table 6.1 and the decision costs; ``runner`` runs the trials."""
    if runner is None:
        with runner_from_args(args) as own:
            return run_experiment(args, own)
    from robot_side.tasks.field_setups import FIGURE_7_4_CONFIGS, TABLE_6_1_CONFIGS
    from robot_side.tasks.obstacle.arbitrator import MODES, TRAINED_BY

    levels = _check(args)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.monotonic()
    train_configs = _train_configs(args)
    training = train(out, configs=train_configs, trials_per_config=args.train_trials,
                     uncertainty=args.train_uncertainty, mistake_rate=args.mistake_rate, seed=args.seed, runner=runner)
    stamp = f"{out.resolve()}@{time.time_ns()}"

    def job(m: str, **trial: Any) -> dict[str, Any]:
        folder = None if TRAINED_BY[m] is None else training[TRAINED_BY[m]]["folder"]
        return {"mode": m, "folder": folder, "stamp": stamp, "keep_states": m == "mrmc", **trial}

    # -- figure 7.4 / table 7.1: every method on the same seeds ----------------------------------
    fig_jobs = [job(m, level=lv, config=cfg, distorted=dist, uncertainty=lv,
                    seed=_trial_seed(args.seed, LEVELS_ALL.index(lv), FIGURE_7_4_CONFIGS.index(cfg), int(dist), i))
                for lv in levels for cfg in FIGURE_7_4_CONFIGS for dist in (False, True) for i in range(args.trials)
                for m in MODES]
    fig = list(zip(fig_jobs, runner.map(trial_job, fig_jobs, "figure 7.4")))
    # -- table 6.1 --------------------------------------------------------------------------------
    t61_jobs = [job(m, config=cfg, distorted=dist, uncertainty=args.table61_uncertainty,
                    seed=_trial_seed(args.seed, 50, TABLE_6_1_CONFIGS.index(cfg), int(dist), i))
                for cfg in TABLE_6_1_CONFIGS for dist in (False, True) for i in range(args.trials)
                for m in TABLE_6_1_METHODS]
    t61 = list(zip(t61_jobs, runner.map(trial_job, t61_jobs, "table 6.1")))

    result = summarise(args, levels, training, fig, t61)
    mrmc_states = [z for jb, r in fig if jb["mode"] == "mrmc" for z in r["finest_states"]]
    result["cost_us"] = decision_costs(out, mrmc_states[:400])
    result["elapsed_s"] = time.monotonic() - t_start
    (out / "results.json").write_text(json.dumps(result, indent=1))
    if not args.no_plots:
        result["plots"] = plot(result, out)
    return result


def summarise(args: argparse.Namespace, levels: tuple[str, ...], training: dict[str, Any],
              fig: list[tuple[dict[str, Any], dict[str, Any]]],
              t61: list[tuple[dict[str, Any], dict[str, Any]]]) -> dict[str, Any]:
    """The tables' numbers from (job, trial) pairs of figure 7.4 and table 6.1 (all, or those finished)."""
    from robot_side.tasks.field_setups import FIGURE_7_4_CONFIGS, TABLE_6_1_CONFIGS
    from robot_side.tasks.obstacle.arbitrator import MODES
    from robot_side.tasks.obstacle.behaviour import ACTION_KINDS

    outcome: dict[str, list[bool]] = {m: [] for m in MODES}
    by_level: dict[str, dict[str, list[bool]]] = {m: {lv: [] for lv in levels} for m in MODES}
    actions: dict[str, Counter] = {m: Counter() for m in MODES}
    failures: dict[str, Counter] = {m: Counter() for m in MODES}
    times: dict[str, list[float]] = {m: [] for m in MODES}
    decide_us: dict[str, list[float]] = {m: [] for m in MODES}
    for jb, r in fig:
        m = jb["mode"]
        outcome[m].append(r["success"])
        by_level[m][jb["level"]].append(r["success"])
        decide_us[m].extend(r["decide_us"])
        if r["success"]:
            actions[m].update(r["actions"])
            times[m].append(r["time_s"])
        else:
            failures[m][r["outcome"]] += 1
    t61_rows: dict[str, dict[str, dict[str, list]]] = {m: {c: {"ok": [], "time": []} for c in TABLE_6_1_CONFIGS}
                                                       for m in TABLE_6_1_METHODS}
    for jb, r in t61:
        row = t61_rows[jb["mode"]][jb["config"]]
        row["ok"].append(r["success"])
        if r["success"]:
            row["time"].append(r["time_s"])

    def mean(values: list[Any]) -> float:
        return float(np.mean(values)) if values else float("nan")

    n_success = {m: int(np.sum(outcome[m])) for m in MODES}
    result: dict[str, Any] = {
        "success": {m: mean(outcome[m]) for m in MODES},
        "actions": {m: {k: (actions[m][k] / n_success[m] if n_success[m] else 0.0) for k in ACTION_KINDS}
                    for m in MODES},
        "success_by_level": {m: {lv: mean(by_level[m][lv]) for lv in levels} for m in MODES},
        "success_ci95": {m: significance.wilson_interval(n_success[m], len(outcome[m])) for m in MODES},
        "failures": {m: dict(failures[m]) for m in MODES},
        "time_s_successful": {m: (float(np.mean(times[m])) if times[m] else None) for m in MODES},
        "decide_us_median": {m: (float(np.median(decide_us[m])) if decide_us[m] else None) for m in MODES},
        "comparisons": {f"{a}-{b}": _paired_diff(outcome[a], outcome[b]) for a, b in COMPARISONS
                        if len(outcome[a]) == len(outcome[b])},
        "table_6_1": {m: {c: {"rate": mean(t61_rows[m][c]["ok"]),
                              "time_s": (float(np.mean(t61_rows[m][c]["time"])) if t61_rows[m][c]["time"] else None),
                              "n": len(t61_rows[m][c]["ok"])}
                          for c in TABLE_6_1_CONFIGS} for m in TABLE_6_1_METHODS},
        "training": training,
        "settings": {"trials": args.trials, "trials_per_mode": max(len(v) for v in outcome.values()),
                     "uncertainty": list(levels), "configs": list(FIGURE_7_4_CONFIGS), "seed": args.seed,
                     "train_trials": args.train_trials, "train_uncertainty": args.train_uncertainty,
                     "train_configs": list(_train_configs(args)), "mistake_rate": args.mistake_rate,
                     "table61_uncertainty": args.table61_uncertainty},
    }
    result["mrmc_low_resolution_share"] = _low_share(result["actions"]["mrmc"])
    return result


def partial_report(stop: Interrupted, args: argparse.Namespace) -> tuple[str, dict[str, Any]]:
    """What the trials finished before Ctrl-C say (no decision costs, no plots)."""
    training = {jb["key"]: r for jb, r in stop.finished.get("training", [])}
    result = summarise(args, _check(args), training, stop.finished.get("figure 7.4", []),
                       stop.finished.get("table 6.1", []))
    for pairs in (stop.finished.get("figure 7.4", []), stop.finished.get("table 6.1", [])):
        for _, r in pairs:
            r.pop("finest_states", None)
    return format_tables(result), result


# The paired comparisons of success the report tests (same seeds).
COMPARISONS: tuple[tuple[str, str], ...] = (
    ("low_mc", "low_m"), ("med_mc", "med_m"), ("high_mc", "high_m"), ("mrmc", "mrte"), ("mrmc", "high_mc"),
    ("mrte", "high_m"),
)


def _low_share(acts: dict[str, float]) -> float | None:
    total = sum(acts.values())
    return None if total == 0 else (acts.get("low_model", 0.0) + acts.get("low_correction", 0.0)) / total


def format_tables(result: dict[str, Any]) -> str:
    from robot_side.tasks.obstacle.behaviour import ACTION_KINDS

    lines = []
    levels = result["settings"]["uncertainty"]
    modes = list(result["success"])
    lines.append(f"Figure 7.4: success rate (%), {result['settings']['trials_per_mode']} trials per method")
    lines.append(f"{'method':<8}" + "".join(f"{lv:>10}" for lv in levels) + f"{'all':>8}   95% CI")
    for m in modes:
        ci = result["success_ci95"][m]
        lines.append(f"{m:<8}" + "".join(f"{100 * result['success_by_level'][m][lv]:>10.0f}" for lv in levels)
                     + f"{100 * result['success'][m]:>8.1f}   [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]")
    lines.append("")
    lines.append("Table 7.1: average number of actions in the successful runs")
    lines.append(f"{'action':<18}" + "".join(f"{m:>8}" for m in modes))
    for k in ACTION_KINDS:
        lines.append(f"{k:<18}" + "".join(f"{result['actions'][m][k]:>8.2f}" for m in modes))
    lines.append("")
    lines.append("Paired differences of success (same seeds), 95% CI:")
    for name, c in result["comparisons"].items():
        lines.append(f"  {name:<16} {100 * c['diff']:+6.1f} points  [{100 * c['ci95'][0]:+.1f}, {100 * c['ci95'][1]:+.1f}]"
                     f"  {'real' if c['significant'] else 'NOT significant'}")
    share = result.get("mrmc_low_resolution_share")
    if share is not None:
        lines.append(f"MRM+C: {100 * share:.0f}% of executed actions at low resolution")
    lines.append("")
    cost = result.get("cost_us")
    if cost is not None:
        lines.append("Cost per decision (median us): " + ", ".join(
            f"{lv} {cost[lv]:.1f} (model only {cost[lv + '_model_only']:.1f}, {cost[lv + '_db_size']} corrections)"
            for lv in ("low", "medium", "high")))
        lines.append("")
    lines.append(f"Table 6.1 (uncertainty {result['settings']['table61_uncertainty']}): rate (%) / time (s)")
    t61 = result["table_6_1"]
    cfgs = list(next(iter(t61.values())))
    lines.append(f"{'method':<8}" + "".join(f"{c:>22}" for c in cfgs))
    for m, row in t61.items():
        cells = []
        for c in cfgs:
            t = row[c]["time_s"]
            cells.append(f"{100 * row[c]['rate']:>12.0f} / {('N/A' if t is None else f'{t:.0f}'):>6}")
        lines.append(f"{m:<8}" + "".join(f"{x:>22}" for x in cells))
    lines.append("")
    lines.append("Training databases: " + "; ".join(f"{k}: {v['databases']}" for k, v in result["training"].items()))
    return "\n".join(lines)


def plot(result: dict[str, Any], out: Path) -> list[str]:
    """figure_7_4.png (success vs uncertainty per method, and overall) and figure_7_5.png (actions)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from robot_side.tasks.obstacle.behaviour import ACTION_KINDS

    modes = list(result["success"])
    levels = result["settings"]["uncertainty"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 4.5), gridspec_kw={"width_ratios": [3, 2]})
    width = 0.8 / len(modes)
    x = np.arange(len(levels))
    for j, m in enumerate(modes):
        ax1.bar(x + (j - len(modes) / 2 + 0.5) * width, [100 * result["success_by_level"][m][lv] for lv in levels],
                width, label=m)
    ax1.set_xticks(x, levels)
    ax1.set_xlabel("uncertainty level")
    ax1.set_ylabel("success rate (%)")
    ax1.set_ylim(0, 105)
    ax1.legend(ncol=4, fontsize=8)
    ax1.set_title("Figure 7.4: success per uncertainty level")
    groups = [("Low", "low_m", "low_mc"), ("Medium", "med_m", "med_mc"), ("High", "high_m", "high_mc"),
              ("Multi", "mrte", "mrmc")]
    gx = np.arange(len(groups))
    for k, (label, color) in enumerate((("model only / MRTE", "tab:blue"), ("M+C / MRM+C", "tab:red"))):
        vals = [100 * result["success"][g[1 + k]] for g in groups]
        errs = np.array([[100 * (result["success"][g[1 + k]] - result["success_ci95"][g[1 + k]][0]),
                          100 * (result["success_ci95"][g[1 + k]][1] - result["success"][g[1 + k]])] for g in groups]).T
        ax2.bar(gx + (k - 0.5) * 0.38, vals, 0.38, yerr=errs, capsize=3, label=label, color=color)
    ax2.set_xticks(gx, [g[0] for g in groups])
    ax2.set_xlabel("resolution (Multi: MRTE vs MRM+C)")
    ax2.set_ylim(0, 105)
    ax2.set_ylabel("success rate (%), all levels")
    ax2.legend(fontsize=8)
    ax2.set_title("overall (95% CI)")
    fig.tight_layout()
    p1 = out / "figure_7_4.png"
    fig.savefig(p1, dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 4))
    bottom = np.zeros(len(modes))
    for k in ACTION_KINDS:
        vals = np.array([result["actions"][m][k] for m in modes])
        ax.bar(modes, vals, bottom=bottom, label=k)
        bottom += vals
    ax.set_xlabel("method")
    ax.set_ylabel("actions per successful run")
    ax.set_title("Table 7.1 / figure 7.5: executed actions by resolution and source")
    ax.legend(fontsize=8)
    fig.tight_layout()
    p2 = out / "figure_7_5.png"
    fig.savefig(p2, dpi=110)
    plt.close(fig)
    return [str(p1), str(p2)]


def main(args: argparse.Namespace) -> int:
    try:
        _check(args)
        runner = runner_from_args(args)
    except ValueError as exc:
        log.error("%s", exc)
        return 2
    result = run_command(runner, lambda r: run_experiment(args, r), lambda stop: partial_report(stop, args),
                         out=args.out, as_json=args.json)
    if isinstance(result, int):
        return result
    print_report(format_tables(result), result, as_json=args.json)
    return 0
