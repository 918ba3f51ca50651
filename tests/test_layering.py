"""Imports follow the data path (DESIGN.md "Layers"): checked on the source, every import.

- ``robot_side`` imports none of ``teleop``, ``sim_bridge``, ``tools``;
- ``sim_bridge`` none of ``teleop``, ``tools``;
- ``teleop`` none of ``tools``, ``sim_bridge``, and of ``robot_side`` only the shared boundary.

Module-level and function-level imports alike (the whole syntax tree is walked), relative
imports resolved, and ``importlib.import_module("...")`` / ``__import__("...")`` with a literal
name count as imports. A lazy ``"module:Class"`` string in a table is not an import: nothing is
loaded until a run picks it (robot_side.common.lazy).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

FORBIDDEN: dict[str, tuple[str, ...]] = {
    "robot_side": ("teleop", "sim_bridge", "tools"),
    "sim_bridge": ("teleop", "tools"),
    "teleop": ("tools", "sim_bridge"),
}
# What teleop may use of robot_side: the link folder (wire schemas, vocabulary, transport, stop
# signals: the daemon's public interface) and the dependency-free helpers every package shares
# (robot_side.common: the lazy "module:Class" resolver, the one config pattern, pacing, stats).
TELEOP_MAY_USE: tuple[str, ...] = ("robot_side.link", "robot_side.common")

# Known violations in files another issue is still moving, until it lands: (file, imported
# module). Empty since i11a's teaching harness (tools/experiments/teaching_episode.py) and vocabulary
# landed; it may only shrink (test_the_allow_list_only_names_live_violations fails on a
# stale entry).
ALLOWED_UNTIL_MERGED: frozenset[tuple[str, str]] = frozenset()


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_module(name: str) -> bool:
    path = ROOT.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def imported_modules(source: str, module: str, *, is_package: bool = False) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``source``, the module ``module``."""
    out: list[tuple[int, str]] = []
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            # ``from pkg import name`` imports the submodule pkg.name when there is one.
            names = []
            for a in node.names:
                sub = f"{target}.{a.name}"
                name = sub if _is_module(sub) else target
                if name not in names:
                    names.append(name)
            out.extend((node.lineno, n) for n in names)
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
            if name in ("import_module", "__import__"):
                out.append((node.lineno, node.args[0].value))
    return out


def _within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def violation(package: str, imported: str) -> bool:
    """Whether a module of ``package`` may not import ``imported``."""
    if any(_within(imported, f) for f in FORBIDDEN[package]):
        return True
    if package == "teleop" and _within(imported, "robot_side") and imported != "robot_side":
        # ``from robot_side import wire`` is recorded as "robot_side" and "robot_side.link.wire".
        return not any(_within(imported, ok) for ok in TELEOP_MAY_USE)
    return False


def find_violations(root: Path = ROOT) -> list[tuple[str, int, str]]:
    """(file relative to root, line, imported module) of every import against the rules."""
    found = []
    for package in FORBIDDEN:
        for path in sorted((root / package).rglob("*.py")):
            module = _module_name(path, root)
            rel = path.relative_to(root).as_posix()
            for line, imported in imported_modules(path.read_text(encoding="utf-8"), module,
                                                   is_package=path.name == "__init__.py"):
                if violation(package, imported):
                    found.append((rel, line, imported))
    return found


def test_no_import_points_up_or_across_the_layers():
    bad = [v for v in find_violations() if (v[0], v[2]) not in ALLOWED_UNTIL_MERGED]
    assert not bad, "imports against the layering rules (DESIGN.md):\n" + "\n".join(
        f"  {f}:{line}: imports {mod}" for f, line, mod in bad)


def test_the_allow_list_only_names_live_violations():
    live = {(f, mod) for f, _, mod in find_violations()}
    stale = sorted(ALLOWED_UNTIL_MERGED - live)
    assert not stale, f"remove these from ALLOWED_UNTIL_MERGED, they are fixed: {stale}"


@pytest.mark.parametrize(("package", "source", "expected"), [
    # A function-level import is an import.
    ("robot_side", "def f():\n    from sim_bridge.field.world import FieldWorld\n", ["sim_bridge.field.world"]),
    ("sim_bridge", "import tools.cli as c\n", ["tools.cli"]),
    ("teleop", "from robot_side import config, daemon\n", ["robot_side.config", "robot_side.daemon"]),
    ("teleop", "from robot_side.recording.logger import SessionLogger\n", ["robot_side.recording.logger"]),
    ("teleop", "from robot_side.walk.advice import ADVICE_KEYS\n", ["robot_side.walk.advice"]),
    ("teleop", "import importlib\nm = importlib.import_module('sim_bridge.world')\n", ["sim_bridge.world"]),
    # Allowed: the boundary, a lazy table (a string, not an import), the lower layers.
    ("teleop", "from robot_side.link import task_wire as tw\nfrom robot_side.link.wire import RobotState\n", []),
    ("teleop", "from robot_side.common.validation import ranged\n", []),
    ("robot_side", "WORLDS = {'field': 'sim_bridge.field.world:FieldWorld'}\n", []),
    ("sim_bridge", "from robot_side.link.task_wire import Pose2D\n", []),
])
def test_the_checker_sees_every_kind_of_import(package, source, expected):
    got = [m for _, m in imported_modules(source, f"{package}.mod") if violation(package, m)]
    assert got == expected


def test_relative_imports_are_resolved():
    src = "from ..daemon import RobotDaemon\nfrom . import live\n"
    assert [m for _, m in imported_modules(src, "robot_side.tasks.live_cli")] == [
        "robot_side.daemon", "robot_side.tasks.live"]
    assert imported_modules("from .world import FieldWorld\n", "sim_bridge.field", is_package=True)[0][1] == \
        "sim_bridge.field.world"


PACKAGES: tuple[str, ...] = ("robot_side", "sim_bridge", "teleop", "tools")


def type_checking_lines(source: str) -> set[int]:
    """The lines of ``if TYPE_CHECKING:`` blocks: imports there name types for a checker and
    load nothing when the code runs."""
    lines: set[int] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.If):
            test = node.test
            name = test.attr if isinstance(test, ast.Attribute) else test.id if isinstance(test, ast.Name) else ""
            if name == "TYPE_CHECKING":
                for child in node.body:
                    lines.update(range(child.lineno, (child.end_lineno or child.lineno) + 1))
    return lines


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """Module -> the project's modules it loads when it runs (any import, module- or
    function-level; not a type hint's import under ``if TYPE_CHECKING:``)."""
    graph: dict[str, set[str]] = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            module = _module_name(path, root)
            source = path.read_text(encoding="utf-8")
            hints = type_checking_lines(source)
            found = imported_modules(source, module, is_package=path.name == "__init__.py")
            graph[module] = {m for line, m in found if m.split(".")[0] in PACKAGES and m != module
                             and line not in hints}
    return graph


def import_circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected group of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue  # a package's name ("robot_side") or a lazy target that is not a file here
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                circles.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return circles


def test_no_two_modules_import_each_other_even_through_others():
    circles = import_circles(import_graph())
    assert not circles, "import circles:\n" + "\n".join("  " + " -> ".join(c) for c in circles)


def test_a_type_hints_import_is_not_a_dependency_at_run_time():
    src = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from a import B\nimport c\n"
    assert type_checking_lines(src) == {3}


def test_the_circle_finder_sees_a_circle_through_a_third_module():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert import_circles(graph) == [["a", "b", "c"]]
    assert import_circles({"a": {"b"}, "b": set()}) == []


def test_the_boundary_teleop_uses_imports_nothing_else_of_robot_side():
    """link/ and common/ stand alone: what teleop may import brings none of the daemon with it."""
    graph = import_graph()
    leaks = sorted((m, d) for m, deps in graph.items() if any(_within(m, ok) for ok in TELEOP_MAY_USE)
                   for d in deps if _within(d, "robot_side") and d != "robot_side"
                   and not any(_within(d, ok) for ok in TELEOP_MAY_USE))
    assert not leaks, "the boundary imports the rest of robot_side:\n" + "\n".join(f"  {m}: {d}" for m, d in leaks)
