"""``mrmc export``: recorded sessions as a LeRobot dataset (v3.0 layout) or as plain Parquet tables.

    mrmc export teach1.rrd teach2.rrd --format lerobot -o datasets/nao_walk
    mrmc export teach1.rrd --format parquet -o tables/

One session is one episode (a walk that ends in a fall stays one episode; its ``fallen``
column says from which tick on). One frame per control tick, 50 per second.

``--format lerobot`` writes LeRobot's dataset v3.0 layout::

    meta/info.json                              codebase_version v3.0, fps 50, robot_type nao, features
    meta/stats.json                             min, max, mean, std, count, q01..q99 per feature
    meta/tasks.parquet                          the task (one: the walk), index "task", column task_index
    meta/episodes/chunk-000/file-000.parquet    one row per episode: length, frame range, per-episode stats
    data/chunk-000/file-000.parquet             the frames of every episode

with the features :data:`FEATURES`: ``observation.state`` (the smoothed sensors and the
measured joints), ``action`` (the final joint command after safety), ``correction.received``
(NaN on ticks without a fresh teacher sample: "no correction" is not "correction = 0"),
``correction.applied``, ``intervening``, ``walk_phase``, ``fallen``, and the times:
``timestamp`` (the nominal tick time, tick / 50 Hz, from the episode's first tick),
``time_s`` (the robot's monotonic clock) and ``tick``.

``--format parquet`` writes ``frames.parquet`` (one flat, named column per signal, one row
per tick of every session) and ``teacher_samples.parquet`` (the raw 1 kHz teacher stream:
every sample the robot received, its receipt time, the tick it arrived in, the channels and
the deadman).

A damaged or truncated session exports every intact frame (and the intact teacher
samples), with a warning naming the file and what was lost.
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.nao_model.body import BODY_JOINT_NAMES
from robot_side.walk.cycle import MODEL_SENSOR_NAMES
from tools.cli import reason
from tools.logs.walk_log import WALK_ENTITIES, WalkSessionLog, read_walk_log, rows_at

log = logging.getLogger(__name__)

FPS = 50
ROBOT_TYPE = "nao"
CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
TASK = "walk forward on the open-loop cycle while a teacher corrects it (Model Plus Correction)"
STATS = ("min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99")

COMMAND = "robot/action/command"
MEASURED = "robot/joints/measured"
TEACHER = "teacher/samples"
STATE_NAMES = (*(f"{s}_smoothed" for s in MODEL_SENSOR_NAMES), *(f"{j}_measured" for j in BODY_JOINT_NAMES))


def _features(signals: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """LeRobot's feature table for a session whose correction signals are ``signals``."""
    def vec(names: tuple[str, ...]) -> dict[str, Any]:
        return {"dtype": "float32", "shape": [len(names)], "names": list(names)}

    def one(dtype: str) -> dict[str, Any]:
        return {"dtype": dtype, "shape": [1], "names": None}

    return {
        "observation.state": vec(STATE_NAMES),
        "action": vec(BODY_JOINT_NAMES),
        "correction.received": vec(signals),
        "correction.applied": vec(signals),
        "intervening": one("bool"),
        "walk_phase": one("int64"),
        "fallen": one("bool"),
        "tick": one("int64"),
        "time_s": one("float64"),
        "timestamp": one("float32"),
        "frame_index": one("int64"),
        "episode_index": one("int64"),
        "index": one("int64"),
        "task_index": one("int64"),
    }


FEATURES = _features(("C_roll_left", "C_pitch_left", "C_roll_right", "C_pitch_right"))


class ExportError(ValueError):
    """Sessions that cannot be exported together; the message says why."""


@dataclass(frozen=True)
class Session:
    """One session's exportable frames: the walk log (intact frames) and the joints at those ticks."""

    log: WalkSessionLog
    command: np.ndarray  # (n, 26) rad
    measured: np.ndarray  # (n, 26) rad
    teacher: dict[str, np.ndarray]  # "teacher_time_s", "tick", "values" (m, C + 1): channels, deadman
    teacher_names: tuple[str, ...]
    damaged: bool
    frames_seen: int


def read_session(path: str | Path) -> Session:
    """The frames of one .rrd that hold every exported column (warns once about what a damaged file lost)."""
    from tools.logs.reader import read_scalar_tables

    path = Path(path)
    tables = read_scalar_tables(path, entities=set(WALK_ENTITIES) | {COMMAND, MEASURED, TEACHER})
    walk = read_walk_log(path, tables=tables)
    n_joints = len(BODY_JOINT_NAMES)
    has_cmd, command = rows_at(tables.series.get(COMMAND, {}).get("tick"), walk.tick, n_joints)
    has_meas, measured = rows_at(tables.series.get(MEASURED, {}).get("tick"), walk.tick, n_joints)
    keep = has_cmd & has_meas
    damaged = tables.recovery.damaged or not keep.all()
    if not keep.all():
        log.warning("%s: %d of %d intact walk frames lack their joint command or measured joints and are left out",
                    path, int((~keep).sum()), len(walk))
    walk = walk.slice(keep)
    names = tables.names.get(TEACHER, (*walk.signal_names, "deadman"))
    by_time = tables.series.get(TEACHER, {}).get("teacher_time")
    by_tick = tables.series.get(TEACHER, {}).get("tick")
    width = len(names)
    if by_time is None or len(by_time) == 0:
        teacher = {"teacher_time_s": np.zeros(0), "tick": np.zeros(0, np.int64), "values": np.zeros((0, width))}
    else:
        ticks = np.full(len(by_time), -1, dtype=np.int64)
        # The rows of one batch carry both timelines; both grow together, so their sorted orders
        # agree exactly when the values do (else the tick is unknown, -1).
        if by_tick is not None and len(by_tick) == len(by_time) and np.array_equal(by_tick.values, by_time.values,
                                                                                    equal_nan=True):
            ticks = by_tick.index
        teacher = {"teacher_time_s": by_time.index / 1e9, "tick": ticks,
                   "values": np.asarray(by_time.values[:, :width], dtype=float)}
    return Session(walk, command[keep], measured[keep], teacher, tuple(names), damaged, len(walk) + int((~keep).sum()))


def _frame_columns(s: Session, episode: int, first_index: int) -> dict[str, np.ndarray]:
    lg = s.log
    n = len(lg)
    fallen = lg.fallen if lg.fallen is not None else np.zeros(n, dtype=bool)
    return {
        "observation.state": np.hstack([lg.sensors_smoothed, s.measured]).astype(np.float32),
        "action": s.command.astype(np.float32),
        "correction.received": lg.received.astype(np.float32),
        "correction.applied": lg.applied.astype(np.float32),
        "intervening": lg.intervening.astype(bool),
        "walk_phase": lg.phase.astype(np.int64),
        "fallen": fallen.astype(bool),
        "tick": lg.tick.astype(np.int64),
        "time_s": lg.time_s.astype(np.float64),
        "timestamp": ((lg.tick - lg.tick[0]) / FPS).astype(np.float32) if n else np.zeros(0, np.float32),
        "frame_index": np.arange(n, dtype=np.int64),
        "episode_index": np.full(n, episode, dtype=np.int64),
        "index": np.arange(first_index, first_index + n, dtype=np.int64),
        "task_index": np.zeros(n, dtype=np.int64),
    }


def _arrow_table(columns: dict[str, np.ndarray]) -> Any:
    import pyarrow as pa

    arrays = {}
    for name, values in columns.items():
        if values.ndim == 2:
            flat = pa.array(values.reshape(-1), type=pa.from_numpy_dtype(values.dtype))
            arrays[name] = pa.FixedSizeListArray.from_arrays(flat, values.shape[1])
        else:
            arrays[name] = pa.array(values)
    return pa.table(arrays)


def feature_stats(values: np.ndarray) -> dict[str, list[float]]:
    """LeRobot's per-feature statistics over frames (NaN, "no correction", left out), as lists."""
    v = np.asarray(values, dtype=np.float64)
    v = v.reshape(len(v), -1)
    out: dict[str, list[float]] = {"count": [len(v)]}
    finite = np.isfinite(v)
    for name, fn in (("min", np.nanmin), ("max", np.nanmax), ("mean", np.nanmean), ("std", np.nanstd)):
        out[name] = [float(fn(v[:, k])) if finite[:, k].any() else 0.0 for k in range(v.shape[1])]
    for q in (1, 10, 50, 90, 99):
        out[f"q{q:02d}"] = [float(np.nanpercentile(v[:, k], q)) if finite[:, k].any() else 0.0
                            for k in range(v.shape[1])]
    return out


def _stats(columns: dict[str, np.ndarray]) -> dict[str, dict[str, list[float]]]:
    skip = {"frame_index", "episode_index", "index", "task_index"}
    return {k: feature_stats(v) for k, v in columns.items() if k not in skip}


def _signals(sessions: list[Session]) -> tuple[str, ...]:
    spaces = {s.log.space for s in sessions}
    if len(spaces) > 1:
        raise ExportError(f"sessions of different correction spaces ({sorted(spaces)}) cannot share one dataset")
    return sessions[0].log.signal_names


def write_lerobot(sessions: list[Session], sources: list[str], out: Path) -> dict[str, Any]:
    """LeRobot dataset v3.0 in ``out``: one episode per session, every frame in one data file."""
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    signals = _signals(sessions)
    features = _features(signals)
    episode_columns, rows, start = [], [], 0
    for e, s in enumerate(sessions):
        cols = _frame_columns(s, e, start)
        episode_columns.append(cols)
        row: dict[str, Any] = {
            "episode_index": e, "tasks": [TASK], "length": len(s.log),
            "data/chunk_index": 0, "data/file_index": 0,
            "dataset_from_index": start, "dataset_to_index": start + len(s.log),
            "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0,
            "source": sources[e], "damaged": s.damaged,
        }
        for feat, st in _stats(cols).items():
            for name, val in st.items():
                row[f"stats/{feat}/{name}"] = val
        rows.append(row)
        start += len(s.log)
    every = {k: np.concatenate([c[k] for c in episode_columns]) for k in episode_columns[0]}
    data_path = out / DATA_PATH.format(chunk_index=0, file_index=0)
    data_path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(_arrow_table(every), data_path)
    episodes_path = out / EPISODES_PATH.format(chunk_index=0, file_index=0)
    episodes_path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(rows), episodes_path)
    pd.DataFrame({"task_index": [0]}, index=pd.Index([TASK], name="task")).to_parquet(out / "meta" / "tasks.parquet")
    (out / "meta" / "stats.json").write_text(json.dumps(_stats(every), indent=1))
    info = {
        "codebase_version": CODEBASE_VERSION, "robot_type": ROBOT_TYPE,
        "total_episodes": len(sessions), "total_frames": int(start), "total_tasks": 1,
        "chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": 100, "video_files_size_in_mb": 200,
        "fps": FPS, "splits": {"train": f"0:{len(sessions)}"},
        "data_path": DATA_PATH, "video_path": None, "features": features,
    }
    (out / "meta" / "info.json").write_text(json.dumps(info, indent=1))
    return {"data": str(data_path), "episodes": str(episodes_path), "info": str(out / "meta" / "info.json")}


def _flat(name: str, values: np.ndarray, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    return {f"{name}.{n}": values[:, i] for i, n in enumerate(names)}


def write_parquet(sessions: list[Session], sources: list[str], out: Path) -> dict[str, Any]:
    """``frames.parquet`` (one named column per signal) and ``teacher_samples.parquet`` (the 1 kHz stream)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    signals = _signals(sessions)
    frames, samples = [], []
    for e, s in enumerate(sessions):
        lg, n = s.log, len(s.log)
        cols: dict[str, Any] = {"episode_index": np.full(n, e, dtype=np.int64), "source": [sources[e]] * n,
                                "tick": lg.tick, "time_s": lg.time_s, "walk_phase": lg.phase,
                                "period_ms": lg.period_ms}
        cols |= _flat("sensors_raw", lg.sensors_raw, MODEL_SENSOR_NAMES)
        cols |= _flat("sensors_smoothed", lg.sensors_smoothed, MODEL_SENSOR_NAMES)
        cols |= _flat("measured", s.measured, BODY_JOINT_NAMES)
        cols |= _flat("command", s.command, BODY_JOINT_NAMES)
        cols |= _flat("correction_received", lg.received, signals)
        cols |= _flat("correction_applied", lg.applied, signals)
        cols |= {"correction_present": lg.has_correction, "intervening": lg.intervening,
                 "fallen": lg.fallen if lg.fallen is not None else np.zeros(n, dtype=bool),
                 "policy": lg.policy if lg.policy is not None else np.zeros(n, dtype=bool),
                 "sample_age_ms": lg.sample_age_ms}
        frames.append(pa.table(cols))
        t = s.teacher
        m = len(t["teacher_time_s"])
        scols: dict[str, Any] = {"episode_index": np.full(m, e, dtype=np.int64), "source": [sources[e]] * m,
                                 "teacher_time_s": t["teacher_time_s"], "tick": t["tick"]}
        channel_names = s.teacher_names[:-1]
        scols |= {n_: t["values"][:, i] for i, n_ in enumerate(channel_names)}
        scols["deadman"] = t["values"][:, -1] > 0.5 if m else np.zeros(0, dtype=bool)
        samples.append(pa.table(scols))
    out.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.concat_tables(frames), out / "frames.parquet")
    pq.write_table(pa.concat_tables(samples, promote_options="default"), out / "teacher_samples.parquet")
    return {"frames": str(out / "frames.parquet"), "teacher_samples": str(out / "teacher_samples.parquet")}


def export(paths: list[str | Path], out: str | Path, *, fmt: str) -> dict[str, Any]:
    """Export ``paths`` to ``out`` in ``fmt`` ("lerobot" or "parquet"); the summary for ``--json``."""
    out = Path(out)
    sessions = [read_session(p) for p in paths]
    sources = [str(p) for p in paths]
    empty = [src for src, s in zip(sources, sessions) if len(s.log) == 0]
    if empty:
        raise ExportError(f"no intact frame to export in {', '.join(empty)}")
    if fmt == "lerobot":
        if (out / "meta").exists():
            shutil.rmtree(out / "meta")  # a dataset is written whole, never appended to
        if (out / "data").exists():
            shutil.rmtree(out / "data")
        files = write_lerobot(sessions, sources, out)
    elif fmt == "parquet":
        files = write_parquet(sessions, sources, out)
    else:
        raise ExportError(f"--format {fmt!r}: lerobot or parquet")
    return {"format": fmt, "out": str(out), "files": files,
            "total_frames": int(sum(len(s.log) for s in sessions)),
            "episodes": [{"source": src, "frames": len(s.log), "frames_seen": s.frames_seen, "damaged": s.damaged,
                          "teacher_samples": len(s.teacher["teacher_time_s"]),
                          "intervening_frames": int(s.log.intervening.sum())}
                         for src, s in zip(sources, sessions)]}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "Export session .rrd files as a LeRobot dataset (v3.0) or as plain Parquet tables."
    parser.add_argument("sessions", nargs="+", help="session .rrd files (one episode each)")
    parser.add_argument("--format", choices=("lerobot", "parquet"), default="lerobot",
                        help="lerobot: LeRobot dataset v3.0 layout; parquet: frames.parquet + teacher_samples.parquet")
    parser.add_argument("-o", "--out", required=True, help="output folder")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    from tools.logs.walk_log import NotAnRrdError, WalkLogError

    try:
        summary = export(args.sessions, args.out, fmt=args.format)
    except (ExportError, NotAnRrdError, WalkLogError, FileNotFoundError) as exc:
        log.error("%s", reason(exc))
        return 2
    if args.json:
        print(json.dumps(summary))
    else:
        for ep in summary["episodes"]:
            print(f"{ep['source']}: {ep['frames']} frames{' (damaged: intact frames only)' if ep['damaged'] else ''}, "
                  f"{ep['teacher_samples']} teacher samples")
        print(f"{summary['format']} export in {summary['out']}: {summary['total_frames']} frames")
    return 0
