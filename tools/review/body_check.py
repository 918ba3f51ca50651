"""``mrmc body check SESSION.rrd``: is the 3D Nao in a recording the robot the joints describe?

Reads back what :mod:`robot_side.recording.body_log` wrote -- the URDF's static joint transforms
(``/tf_static``), the per-tick joint transforms, the base pose -- and the tick's measured
joints (``robot/joints/measured``). For every tick it composes the feet (``l_sole``,
``r_sole``) from the recorded transforms alone, torso -> ... -> sole, and compares them with
the project's own forward kinematics (:func:`robot_side.nao_model.kinematics.link_poses`) of
the measured joints. It reports which URDF joints have a transform on every tick, the ticks
with a base pose, and the largest foot position difference (mm).

It also checks the correction arrows (``robot/body/correction``) as the viewer will meet them:
their columns must have the exact Arrow types of Rerun's own ``Position3D`` / ``Vector3D``
components (the viewer skips, with a warning, a column of any other type, e.g. one whose items
are nullable), two arrows a tick, and each tick's arrows must be what
:func:`robot_side.recording.body_log.correction_arrows` draws for the tick's applied correction
(``robot/correction/applied``, its space named by its series names).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.recording.body_log import BASE_PATH, CORRECTION_PATH, JOINT_TRANSFORMS_PATH, correction_arrows
from robot_side.nao_model.kinematics import link_poses, pose_matrix, rotation_from_quaternion
from robot_side.nao_model.params import LINKS, ROOT_LINK, SOLE_LINKS

log = logging.getLogger("mrmc.body")

MEASURED_PATH = "robot/joints/measured"
APPLIED_PATH = "robot/correction/applied"
FOOT_TOLERANCE_MM = 1.0
# The arrows are float32 in the file: a few micrometres of rounding on ~10 cm vectors.
ARROW_TOLERANCE_MM = 0.01
_ARROW_COLUMNS = {"Arrows3D:origins": "Position3D", "Arrows3D:vectors": "Vector3D"}
_REVOLUTE_CHILDREN = tuple(link.name for link in LINKS if link.joint_type == "revolute")
_FIXED_CHILDREN = tuple(link.name for link in LINKS if link.parent is not None and link.joint_type == "fixed")


class BodyLogError(ValueError):
    """The recording has no 3D body (recorded before it was logged, or with ``body=False``)."""


@dataclass(frozen=True)
class BodyRecord:
    """The body transforms of a recording.

    Attributes:
        static: child frame -> (parent frame, (4, 4)) from /tf_static (the URDF's fixed and
            zero-angle joints as the loader logged them).
        joints: tick -> child frame -> (parent frame, (4, 4)).
        base: tick -> (4, 4) pose of the torso in the world.
        arrows: tick -> (origins (n, 3), vectors (n, 3)) of the correction arrows.
        arrow_type_errors: each arrow column whose Arrow type is not the viewer's, with both types.
        recovery: what reading the file recovered (a truncated file: ``recovery.damaged``).
    """

    static: dict[str, tuple[str, np.ndarray]]
    joints: dict[int, dict[str, tuple[str, np.ndarray]]]
    base: dict[int, np.ndarray]
    arrows: dict[int, tuple[np.ndarray, np.ndarray]]
    arrow_type_errors: list[str]
    recovery: Any = None


def _column(batch: Any, name: str) -> list[Any]:
    return batch.column(batch.schema.get_field_index(name)).to_pylist()


def _transforms(batch: Any) -> list[tuple[str | None, str | None, np.ndarray]]:
    names = set(batch.schema.names)
    n = batch.num_rows
    child = _column(batch, "Transform3D:child_frame") if "Transform3D:child_frame" in names else [None] * n
    parent = _column(batch, "Transform3D:parent_frame") if "Transform3D:parent_frame" in names else [None] * n
    quat = _column(batch, "Transform3D:quaternion")
    trans = _column(batch, "Transform3D:translation")
    out = []
    for c, p, q, t in zip(child, parent, quat, trans):
        pose = pose_matrix(rotation_from_quaternion(np.asarray(q[0])), np.asarray(t[0]))
        out.append((c[0] if c else None, p[0] if p else None, pose))
    return out


def read_body(path: str | Path) -> BodyRecord:
    """The body transforms of ``path`` (raises BodyLogError when there are none)."""
    from tools.logs.reader import read_chunks

    import rerun as rr

    chunks, recovery = read_chunks(path, entities={JOINT_TRANSFORMS_PATH, BASE_PATH, CORRECTION_PATH, "tf_static"})
    static: dict[str, tuple[str, np.ndarray]] = {}
    joints: dict[int, dict[str, tuple[str, np.ndarray]]] = {}
    base: dict[int, np.ndarray] = {}
    arrows: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    type_errors: set[str] = set()
    for chunk, batch in chunks:
        entity = chunk.entity_path.lstrip("/")
        if entity == "tf_static" and chunk.is_static:
            for child, parent, pose in _transforms(batch):
                static[child] = (parent, pose)
        elif entity == JOINT_TRANSFORMS_PATH and not chunk.is_static:
            for tick, (child, parent, pose) in zip(_column(batch, "tick"), _transforms(batch)):
                joints.setdefault(int(tick), {})[child] = (parent, pose)
        elif entity == BASE_PATH and not chunk.is_static:
            for tick, (_, _, pose) in zip(_column(batch, "tick"), _transforms(batch)):
                base[int(tick)] = pose
        elif entity == CORRECTION_PATH and not chunk.is_static:
            for column, component in _ARROW_COLUMNS.items():
                expected = getattr(rr.components, component).arrow_type()
                found = batch.schema.field(column).type.value_type if column in batch.schema.names else None
                if found != expected:
                    type_errors.add(f"{column} is {found}, the viewer's {component} is {expected}")
            if not type_errors:
                for tick, o, v in zip(_column(batch, "tick"), _column(batch, "Arrows3D:origins"),
                                      _column(batch, "Arrows3D:vectors")):
                    arrows[int(tick)] = (np.asarray(o, dtype=float), np.asarray(v, dtype=float))
    if not joints:
        raise BodyLogError(f"{path}: no {JOINT_TRANSFORMS_PATH} in this recording (no 3D body logged)")
    return BodyRecord(static, joints, base, arrows, sorted(type_errors), recovery)


def compose(record: BodyRecord, tick: int, link: str) -> np.ndarray:
    """``link``'s pose in the torso frame from the recorded transforms of ``tick`` alone."""
    dynamic = record.joints.get(tick, {})
    pose = np.eye(4)
    frame = link
    while frame != ROOT_LINK:
        if frame in dynamic:
            parent, step = dynamic[frame]
        elif frame in record.static:
            parent, step = record.static[frame]
        else:
            raise BodyLogError(f"tick {tick}: no transform for frame {frame!r}")
        pose = step @ pose
        frame = parent
    return pose


def check(path: str | Path) -> dict[str, Any]:
    """The figures of the module docstring, as one dict."""
    from tools.logs.reader import read_scalar_tables

    from robot_side.link.vocabulary import space_of_signals

    record = read_body(path)
    tables = read_scalar_tables(path, entities={MEASURED_PATH, APPLIED_PATH})
    measured = tables.series[MEASURED_PATH]["tick"]
    by_tick = {int(k): v for k, v in zip(measured.index, measured.values)}
    applied_series = tables.series.get(APPLIED_PATH, {}).get("tick")
    applied = {} if applied_series is None else {int(k): v for k, v in zip(applied_series.index,
                                                                           applied_series.values)}
    space = space_of_signals(tables.names.get(APPLIED_PATH, ())) or "joint"
    ticks = sorted(by_tick)
    ticks_seen = len(ticks)
    damaged = record.recovery is not None and record.recovery.damaged
    # A cut file (or its repaired copy) ends each entity at its own last whole message: the check
    # covers the ticks every entity kept. An intact recording's entities all end on its last tick.
    last = min(max(d) if d else -1 for d in (record.joints, record.base, record.arrows, applied, by_tick))
    ticks = [k for k in ticks if k <= last]
    complete = [k for k in ticks if all(c in record.joints.get(k, {}) for c in _REVOLUTE_CHILDREN)]
    missing = sorted({c for k in ticks for c in _REVOLUTE_CHILDREN if c not in record.joints.get(k, {})})
    errors_mm = []
    for k in complete:
        fk = link_poses(by_tick[k])
        for sole in SOLE_LINKS:
            errors_mm.append(1e3 * float(np.linalg.norm(compose(record, k, sole)[:3, 3] - fk[sole][:3, 3])))
    err = np.asarray(errors_mm)
    arrow_errors_mm = []
    for k in ticks:
        if k in record.arrows and k in applied:
            origins, vectors = record.arrows[k]
            want_o, want_v = correction_arrows(by_tick[k], applied[k], space)
            if origins.shape != want_o.shape or vectors.shape != want_v.shape:
                arrow_errors_mm.append(np.inf)
                continue
            arrow_errors_mm.append(1e3 * float(max(np.abs(origins - want_o).max(), np.abs(vectors - want_v).max())))
    arrow_err = np.asarray(arrow_errors_mm)
    arrows_ok = (not record.arrow_type_errors and len(arrow_err) == len(ticks) > 0
                 and float(arrow_err.max()) <= ARROW_TOLERANCE_MM)
    return {
        "rrd": str(path),
        "ticks": len(ticks),
        "urdf_joints": len(_REVOLUTE_CHILDREN) + len(_FIXED_CHILDREN),
        "revolute_joints": len(_REVOLUTE_CHILDREN),
        "fixed_joints_static": sum(c in record.static for c in _FIXED_CHILDREN),
        "ticks_with_every_joint": len(complete),
        "joints_missing_somewhere": missing,
        "ticks_with_base_pose": sum(k in record.base for k in ticks),
        "foot_error_mm_max": float(err.max()) if err.size else None,
        "foot_error_mm_p50": float(np.median(err)) if err.size else None,
        "foot_tolerance_mm": FOOT_TOLERANCE_MM,
        "correction_space": space,
        "arrow_type_errors": record.arrow_type_errors,
        "ticks_with_arrows": len(arrow_err),
        "arrow_error_mm_max": float(arrow_err.max()) if arrow_err.size else None,
        "arrows_ok": bool(arrows_ok),
        "ticks_seen": ticks_seen,
        "damaged": damaged,
        "truncated": bool(damaged and record.recovery.truncated),
        "damage": record.recovery.note(len(ticks), ticks_seen) if damaged else None,
        "ok": bool(err.size and len(complete) == len(ticks) and err.max() <= FOOT_TOLERANCE_MM
                   and all(k in record.base for k in ticks) and arrows_ok),
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "Is the 3D Nao in a recording the robot its measured joints describe?"
    parser.add_argument("session", type=Path, help="a session .rrd (mrmc robot --record, mrmc demo)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    from tools.cli import reason
    from tools.logs.reader import NotAnRrdError

    try:
        result = check(args.session)
    except (FileNotFoundError, NotAnRrdError, BodyLogError) as exc:
        print(f"mrmc body check: {reason(exc)}", file=sys.stderr)
        return 2
    if result["damage"]:
        print(f"mrmc body check: {result['damage']}", file=sys.stderr)
    if args.json:
        print(json.dumps(result))
    else:
        tail = result["ticks_seen"] - result["ticks"]
        print(f"ticks                  {result['ticks']}"
              + (f" (the ticks every entity kept; the last {tail} of {result['ticks_seen']} lack some rows: "
                 "a cut or repaired file)" if tail else ""))
        print(f"URDF joints            {result['urdf_joints']} ({result['revolute_joints']} revolute, per tick; "
              f"{result['fixed_joints_static']} fixed, static)")
        print(f"ticks with every joint {result['ticks_with_every_joint']}"
              + (f"  (missing: {', '.join(result['joints_missing_somewhere'])})"
                 if result["joints_missing_somewhere"] else ""))
        print(f"ticks with base pose   {result['ticks_with_base_pose']}")
        print(f"feet vs own FK         max {result['foot_error_mm_max']:.2g} mm, median "
              f"{result['foot_error_mm_p50']:.2g} mm (tolerance {FOOT_TOLERANCE_MM} mm)")
        if result["arrow_type_errors"]:
            print("correction arrows      NOT DRAWN by the viewer: " + "; ".join(result["arrow_type_errors"]))
        else:
            err_text = ("" if result["arrow_error_mm_max"] is None
                        else f", max {result['arrow_error_mm_max']:.2g} mm from the applied correction")
            print(f"correction arrows      {result['ticks_with_arrows']} ticks ({result['correction_space']} "
                  f"space{err_text}; tolerance {ARROW_TOLERANCE_MM} mm)")
        print(f"verdict                {'ok' if result['ok'] else 'MISMATCH'}")
    return 0 if result["ok"] else 1
