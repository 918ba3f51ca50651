"""The field's truth is privileged (beside tests/test_layering.py, on the source the same way).

``robot_side.link.field_geometry.FieldTruth`` -- the true robot pose, ball and obstacles -- is
what a person at the field sees: the world makes it, the scripted teachers (``teleop.teachers``)
judge with it, the experiments score with it. No ``robot_side`` module names ``FieldTruth`` or
asks a world for its ``truth()`` beyond the few listed below with their reason, and no teacher
method there (``observe``, ``review``) takes a ``truth``: the robot hands a teacher its
perception and decisions, a teacher sees the field for itself.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# robot_side.link.field_geometry.FieldTruth (the true robot pose, ball and obstacles) is what a
# person at the field sees: the world makes it, the scripted teachers (teleop.teachers) judge
# with it, the experiments score with it. Under robot_side, only these modules name it...
MAY_NAME_THE_TRUTH: dict[str, str] = {
    "robot_side/link/field_geometry.py": "defines it, for the world and the teachers",
    "robot_side/tasks/field_log.py": "draws it beside the belief in the field recording, for whoever reviews it",
}
# ...only these ask a world for it (``world.truth()``)...
MAY_ASK_FOR_THE_TRUTH: dict[str, str] = {
    "robot_side/tasks/obstacle/behaviour.py": "the trial's referee: the true path and a collision",
    "robot_side/tasks/dribble/behaviour.py": "the episode's referee: the ball's true path, goal, out, a collision",
    "robot_side/tasks/live.py": "the recording link hands it to the field recording",
}
# ...and no teacher is handed it: a teacher's ``observe`` / ``review`` under robot_side takes
# no ``truth`` (the robot shows its perception and decisions; a teacher sees the field itself).
TEACHER_METHODS = ("observe", "review")


def truth_uses(source: str) -> tuple[list[int], list[int], list[int]]:
    """(lines naming FieldTruth, lines calling ``.truth()``, lines of a teacher method taking ``truth``)."""
    names, calls, handed = [], [], []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Name) and node.id == "FieldTruth" \
                or isinstance(node, ast.Attribute) and node.attr == "FieldTruth":
            names.append(node.lineno)
        elif isinstance(node, ast.ImportFrom) and any(a.name == "FieldTruth" for a in node.names):
            names.append(node.lineno)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.strip() == "FieldTruth":
            names.append(node.lineno)  # a string annotation
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "truth":
            calls.append(node.lineno)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name in TEACHER_METHODS:
            args = node.args.posonlyargs + node.args.args + node.args.kwonlyargs
            if any(a.arg == "truth" for a in args):
                handed.append(node.lineno)
    return names, calls, handed


def _truth_report(root: Path = ROOT) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {"names": [], "calls": [], "handed": []}
    for path in sorted((root / "robot_side").rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        names, calls, handed = truth_uses(path.read_text(encoding="utf-8"))
        out["names"] += [f"{rel}:{n}" for n in names if rel not in MAY_NAME_THE_TRUTH]
        out["calls"] += [f"{rel}:{n}" for n in calls if rel not in MAY_ASK_FOR_THE_TRUTH]
        out["handed"] += [f"{rel}:{n}" for n in handed]
    return out


def test_no_robot_side_module_reads_the_privileged_field_truth():
    found = _truth_report()
    assert not found["names"], "robot_side modules naming FieldTruth (DESIGN.md):\n  " + "\n  ".join(found["names"])
    assert not found["calls"], "robot_side modules asking a world for its truth:\n  " + "\n  ".join(found["calls"])
    assert not found["handed"], "teacher methods under robot_side taking the truth:\n  " + "\n  ".join(found["handed"])


def test_the_truth_exceptions_are_live_files():
    for rel in (*MAY_NAME_THE_TRUTH, *MAY_ASK_FOR_THE_TRUTH):
        assert (ROOT / rel).is_file(), f"{rel} is gone: remove it from the exceptions"


@pytest.mark.parametrize(("source", "expected"), [
    ("from robot_side.link.field_geometry import FieldTruth\n", ([1], [], [])),
    ("import robot_side.link.field_geometry as fg\ndef f(t: fg.FieldTruth): ...\n", ([2], [], [])),
    ("def f(t: 'FieldTruth'): ...\n", ([1], [], [])),
    ("def run(world):\n    return world.truth().ball_xy_m\n", ([], [2], [])),
    ("class T:\n    def observe(self, truth, perception): ...\n", ([], [], [2])),
    ("class T:\n    def review(self, decision, *, truth=None): ...\n", ([], [], [2])),
    # Not a use: the word in prose, another method named truth, a teacher without it.
    ("'''The robot never reads FieldTruth.'''\nx = world.truth\n", ([], [], [])),
    ("class T:\n    def review(self, decision): ...\n", ([], [], [])),
])
def test_the_truth_checker_sees_every_kind_of_use(source, expected):
    assert truth_uses(source) == expected
