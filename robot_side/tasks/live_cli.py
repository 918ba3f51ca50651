"""``mrmc task {obstacle,dribble}``: run a task domain live, every decision broadcast to the
teacher console over Zenoh (thesis 6.1.4, fig. 6.7).

``--mode train``: the console's human is the teacher (fig. 3.3 for obstacle avoidance, thesis
5.6.1 for dribbling); each decision waits up to ``--wait-s`` for a command and the
demonstration is stored once, in the database ``--db-dir`` that autonomous mode and the
experiments read (the one layout of ``robot_side.tasks.databases``).
``--mode auto``: fig. 3.4 / fig. 5.7 with the databases in ``--db-dir`` (models only when
there are none); decisions are still broadcast, nothing waits.

By default the robot listens on loopback port 7447 and ``mrmc console`` connects there.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.common.lazy import resolve
from robot_side.tasks.databases import DRIBBLE_CORRECTION_FILE, has_databases
from robot_side.tasks.field_log import FieldLog
from robot_side.tasks.field_setups import CASES, OBSTACLE_CONFIGS
from robot_side.link.transport import (
    Keys,
    ZenohConfigError,
    add_session_arguments,
    command_line_config,
    open_session,
    session_endpoints,
    session_keys,
)
from robot_side.recording.viewer import ViewerOptionError, add_viewer_arguments, viewer_options

log = logging.getLogger(__name__)

TASKS = ("obstacle", "dribble")
MODES = ("train", "auto")
DRIBBLE_METHODS = ("m", "mc")
# Short names for the obstacle configurations of fig. 7.3 (the rest are behaviour's own names).
CONFIG_ALIASES = {"a": "config_a", "b": "config_b"}
DEFAULT_WAIT_S = 5.0
# The worlds a task runs in, named lazily: the robot's side never imports a simulator.
WORLDS: dict[str, str] = {"field": "sim_bridge.field.world:FieldWorld"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from robot_side.tasks.obstacle.arbitrator import MODES as OBSTACLE_METHODS

    parser.description = "Run a task domain live: decisions to the teacher console over Zenoh."
    parser.add_argument("task", choices=TASKS, help="task domain")
    parser.add_argument("--mode", choices=MODES, default="train",
                        help="train: the console's teacher reviews each decision (fig. 3.3); "
                             "auto: autonomous execution (fig. 3.4), decisions still broadcast (default train)")
    parser.add_argument("--method", default=None,
                        help=f"obstacle: one of {', '.join(OBSTACLE_METHODS)} (default mrmc); "
                             f"dribble: {' or '.join(DRIBBLE_METHODS)} (default mc)")
    parser.add_argument("--trials", type=int, default=1, help="trials / episodes (default 1)")
    parser.add_argument("--config", default=None,
                        help="obstacle: empty, one_centre, three_circle, config_a (a), config_b (b) (default a); "
                             "dribble: case1, case2, case3 (default case1)")
    parser.add_argument("--uncertainty", default="low",
                        help="none, low, medium, moderate, heavy (thesis 7.3; default low)")
    parser.add_argument("--seed", type=int, default=0, help="world seed of the first trial (default 0)")
    parser.add_argument("--db-dir", default=None,
                        help="the databases (default ./task-databases/<task>-<method>; mrte uses mrmc's)")
    parser.add_argument("--session-id", default=None, help="teaching session stamped on records (default: UTC time)")
    parser.add_argument("--max-decisions", type=int, default=None, help="obstacle: decisions per trial (default 40)")
    parser.add_argument("--timeout-s", type=float, default=None,
                        help="dribble: simulated seconds per episode (default 300)")
    add_session_arguments(parser, listens=True)
    parser.add_argument("--wait-s", type=float, default=DEFAULT_WAIT_S,
                        help=f"train: how long each decision waits for the teacher (default {DEFAULT_WAIT_S})")
    parser.add_argument("--speak", action="store_true", help="announce each decision by speech (espeak-ng)")
    parser.add_argument("--record", metavar="OUT.rrd",
                        help="draw every decision on the field in a Rerun recording here (poses, obstacles, ball, "
                             "free-space slots, the chosen action and who chose it)")
    add_viewer_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON summary on stdout")


def _obstacle_config(name: str | None) -> tuple[str, tuple]:
    key = CONFIG_ALIASES.get(name or "a", name or "a")
    if key not in OBSTACLE_CONFIGS:
        raise ValueError(f"--config {name!r}: one of {sorted(OBSTACLE_CONFIGS)} or {sorted(CONFIG_ALIASES)}")
    return key, OBSTACLE_CONFIGS[key]


def _diff(after: dict[str, int], before: dict[str, int]) -> dict[str, int]:
    return {k: int(after[k] - before.get(k, 0)) for k in after}


def run_obstacle(session: Any, keys: Keys, *, mode: str = "train", method: str = "mrmc", trials: int = 1,
                 config: str | None = None, uncertainty: str = "low", seed: int = 0, db_dir: str | Path,
                 wait_s: float = DEFAULT_WAIT_S, session_id: str = "live", speak: bool = False,
                 max_decisions: int | None = None,
                 on_trial: Callable[[dict[str, Any]], None] | None = None,
                 field_log: Any = None) -> dict[str, Any]:
    """Obstacle-avoidance trials with every decision on the console (and, with ``field_log``, on
    the field in Rerun); returns the summary."""
    from robot_side.tasks.console_link import TaskRobotLink
    from robot_side.tasks.live import (
        ConsoleTeacher,
        PublishingController,
        RecordingLink,
    )
    from robot_side.tasks.obstacle.arbitrator import MODES as METHODS
    from robot_side.tasks.obstacle.arbitrator import (
        TRAINED_BY,
        ObstacleDatabases,
        ObstacleMRMC,
    )
    from robot_side.tasks.obstacle.behaviour import TrialConfig, run_trial, start_pose

    FieldWorld = resolve(WORLDS["field"], what="world")

    if method not in METHODS:
        raise ValueError(f"--method {method!r}: one of {METHODS}")
    if mode == "train" and TRAINED_BY[method] is None:
        raise ValueError(f"--method {method}: the model alone learns nothing; train one of "
                         f"{[m for m in METHODS if TRAINED_BY[m]]}")
    cfg_name, obstacles = _obstacle_config(config)
    trial_cfg = TrialConfig() if max_decisions is None else TrialConfig(max_decisions=max_decisions)
    db_dir = Path(db_dir)
    with ExitStack() as stack:
        dbs = None
        if mode == "train":
            dbs = stack.enter_context(ObstacleDatabases(db_dir))
        elif has_databases(db_dir, "obstacle"):
            dbs = stack.enter_context(ObstacleDatabases(db_dir, readonly=True))
        else:
            log.info("no databases in %s: models only", db_dir)
        before = dbs.counts() if dbs is not None else {}
        controller = ObstacleMRMC(method, dbs)
        # databases=None: train_decision stores each demonstration once, in ``dbs``.
        link = stack.enter_context(TaskRobotLink(session, keys, task="obstacle", databases=None,
                                                 session_id=session_id, speech=speak))
        if field_log is not None:
            link = RecordingLink(link, field_log)
        teacher = ConsoleTeacher(link, wait_s=wait_s) if mode == "train" else None
        results = []
        publisher = None
        rng = np.random.default_rng(seed)
        for i in range(trials):
            pose = start_pose(rng)
            with FieldWorld(seed=seed + i, uncertainty=uncertainty, obstacles=obstacles, robot_pose=pose) as world:
                if isinstance(link, RecordingLink):
                    link.world = world
                if teacher is not None:
                    if i:
                        teacher.new_episode()
                    r = run_trial(world, controller, config=trial_cfg, teacher=teacher, session=session_id)
                else:
                    if publisher is None:
                        publisher = PublishingController(controller, link, world)
                    else:
                        publisher.world = world
                        publisher.new_episode()
                    r = run_trial(world, publisher, config=trial_cfg)
            row = {"trial": i + 1, "outcome": r.outcome, "success": r.success, "time_s": round(r.time_s, 2),
                   "decisions": r.decisions, "actions": dict(r.actions),
                   "destinations_xy_m": [[round(x, 4), round(y, 4)] for x, y in r.destinations_xy_m]}
            results.append(row)
            log.info("trial %d/%d: %s in %.1f s, %d decisions, actions %s", i + 1, trials, r.outcome, r.time_s,
                     r.decisions, dict(r.actions))
            if on_trial is not None:
                on_trial(row)
        counters = (teacher or publisher).counters.as_dict() if (teacher or publisher) else {}
        after = dbs.counts() if dbs is not None else {}
        return {"task": "obstacle", "mode": mode, "method": method, "config": cfg_name, "uncertainty": uncertainty,
                "trials": trials, "successes": sum(r["success"] for r in results), "results": results,
                "db_dir": str(db_dir), "demonstrations_stored": _diff(after, before) if mode == "train" else {},
                "demonstrations_total": after, "commands": counters, "link": link.counters.as_dict()}


def run_dribble(session: Any, keys: Keys, *, mode: str = "train", method: str = "mc", trials: int = 1,
                config: str | None = None, uncertainty: str = "low", seed: int = 0, db_dir: str | Path,
                wait_s: float = DEFAULT_WAIT_S, session_id: str = "live", speak: bool = False,
                timeout_s: float | None = None,
                on_trial: Callable[[dict[str, Any]], None] | None = None,
                field_log: Any = None) -> dict[str, Any]:
    """Dribbling episodes (table 5.1's cases) with every decision on the console (and, with
    ``field_log``, on the field in Rerun)."""
    from robot_side.tasks.console_link import TaskRobotLink
    from robot_side.tasks.dribble.behaviour import DEFAULT_TIMEOUT_S, run_episode
    from robot_side.tasks.dribble.correction import DribbleCorrections
    from robot_side.tasks.dribble.reuse import DribbleMC
    from robot_side.tasks.live import (
        ConsoleDribbleTeacher,
        PublishingDecider,
        RecordingLink,
    )

    FieldWorld = resolve(WORLDS["field"], what="world")

    if method not in DRIBBLE_METHODS:
        raise ValueError(f"--method {method!r}: one of {DRIBBLE_METHODS}")
    case_name = config or "case1"
    if case_name not in CASES:
        raise ValueError(f"--config {case_name!r}: one of {sorted(CASES)}")
    case = CASES[case_name]
    db_path = Path(db_dir) / DRIBBLE_CORRECTION_FILE
    with ExitStack() as stack:
        corr = None
        if mode == "train" or method == "mc":
            if mode == "train":
                Path(db_dir).mkdir(parents=True, exist_ok=True)
                corr = stack.enter_context(DribbleCorrections.open(db_path, session=session_id))
            elif db_path.exists():
                corr = stack.enter_context(DribbleCorrections.open(db_path, readonly=True))
        before = corr.counts() if corr is not None else {}
        # Training stores even under "m" (the teacher's corrections are demonstrations), but
        # the Model-only decider never reuses them.
        decider = DribbleMC(corrections=corr if method == "mc" else None)
        link = stack.enter_context(TaskRobotLink(session, keys, task="dribble", databases=None,
                                                 session_id=session_id, speech=speak))
        if field_log is not None:
            link = RecordingLink(link, field_log)
        teacher = publisher = None
        results = []
        for i in range(trials):
            with FieldWorld(seed=seed + i, uncertainty=uncertainty, obstacles=case.obstacles,
                            robot_pose=case.robot_pose, ball_xy_m=case.ball_xy_m) as world:
                if isinstance(link, RecordingLink):
                    link.world = world
                if mode == "train":
                    if teacher is None:
                        teacher = ConsoleDribbleTeacher(link, world, wait_s=wait_s)
                    else:
                        teacher.world = world
                        teacher.new_episode()
                    r = run_episode(world, decider, teacher=teacher, corrections=corr,
                                    timeout_s=timeout_s or DEFAULT_TIMEOUT_S)
                else:
                    if publisher is None:
                        publisher = PublishingDecider(decider, link, world)
                    else:
                        publisher.world = world
                        publisher.new_episode()
                    r = run_episode(world, publisher, timeout_s=timeout_s or DEFAULT_TIMEOUT_S)
            row = {"trial": i + 1, "outcome": r.outcome, "success": r.scored, "time_s": round(r.time_s, 2),
                   "decisions": len(r.decisions), "corrections": r.corrections,
                   "actions": [[d.action, d.direction, d.action_source] for d in r.decisions]}
            results.append(row)
            log.info("episode %d/%d: %s in %.1f s, %d decisions", i + 1, trials, r.outcome, r.time_s,
                     len(r.decisions))
            if on_trial is not None:
                on_trial(row)
        live = teacher or publisher
        after = corr.counts() if corr is not None else {}
        return {"task": "dribble", "mode": mode, "method": method, "config": case_name, "uncertainty": uncertainty,
                "trials": trials, "successes": sum(r["success"] for r in results), "results": results,
                "db_dir": str(db_dir), "demonstrations_stored": _diff(after, before) if mode == "train" else {},
                "demonstrations_total": after, "commands": live.counters.as_dict() if live else {},
                "link": link.counters.as_dict()}


def main(args: argparse.Namespace) -> int:
    method = args.method or ("mrmc" if args.task == "obstacle" else "mc")
    if args.trials < 1:
        print("mrmc task: --trials must be >= 1", file=sys.stderr)
        return 2
    db_key = method
    if args.task == "obstacle":
        from robot_side.tasks.obstacle.arbitrator import TRAINED_BY

        # MRTE runs on the arbitrator an MRM+C session trained (its elaborations), as in the experiment.
        db_key = TRAINED_BY.get(method) or method
    db_dir = Path(args.db_dir or Path("task-databases") / f"{args.task}-{db_key}")
    session_id = args.session_id or time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    listen, connect = session_endpoints(args, listens=True)
    try:
        zenoh_conf = command_line_config(args.zenoh_config, listen=args.listen, connect=args.connect,
                                         default_listen=listen)
    except ZenohConfigError as exc:
        print(f"mrmc task: {exc}", file=sys.stderr)
        return 2
    keys = session_keys(args)

    def on_trial(row: dict[str, Any]) -> None:
        if not args.json:
            print(f"trial {row['trial']}: {row['outcome']} in {row['time_s']} s, {row['decisions']} decisions",
                  flush=True)

    common: dict[str, Any] = {
        "mode": args.mode, "method": method, "trials": args.trials, "config": args.config,
        "uncertainty": args.uncertainty, "seed": args.seed, "db_dir": db_dir, "wait_s": args.wait_s,
        "session_id": session_id, "speak": args.speak, "on_trial": on_trial}
    try:
        viewer = viewer_options(args)
    except ViewerOptionError as exc:
        print(f"mrmc task: {exc}", file=sys.stderr)
        return 2
    try:
        session = open_session(zenoh_conf, what=f"mrmc task (listen {listen}, connect {connect})")
    except ZenohConfigError as exc:  # one line, not a traceback, for a busy port
        print(f"mrmc task: {exc}", file=sys.stderr)
        return 3
    try:
        field_log = FieldLog(record_path=args.record, viewer=viewer)
    except ViewerOptionError as exc:  # a --serve-web port taken
        session.close()
        print(f"mrmc task: {exc}", file=sys.stderr)
        return 2
    try:
        if args.task == "obstacle":
            summary = run_obstacle(session, keys, max_decisions=args.max_decisions, field_log=field_log, **common)
        else:
            summary = run_dribble(session, keys, timeout_s=args.timeout_s, field_log=field_log, **common)
    except ValueError as exc:
        print(f"mrmc task: {exc}", file=sys.stderr)
        return 2
    finally:
        field_log.close()
        session.close()
    if args.record:
        summary["rrd"] = args.record
    summary["endpoints"] = {"listen": listen, "connect": connect}
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{summary['successes']}/{summary['trials']} successful; stored {summary['demonstrations_stored']}; "
              f"commands {summary['commands']}")
    return 0
