"""The tree a newcomer reads: rooms of a legible size, test files that mirror the packages, and the
README's map ("Where things live") naming exactly the packages there are."""

from __future__ import annotations

import re
from pathlib import Path

from tests.test_layering import PACKAGES, ROOT

MOST_MODULES_PER_PACKAGE = 15
MOST_TOP_LEVEL_MODULES = {"robot_side": 8, "tools": 8}


def packages(root: Path = ROOT) -> list[str]:
    """Every package directory (one with an ``__init__.py``) of the four, as a relative path."""
    return sorted(p.parent.relative_to(root).as_posix() for top in PACKAGES for p in (root / top).rglob("__init__.py"))


def modules_at_top(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.glob("*.py") if p.name != "__init__.py")


def readme_map(text: str) -> list[str]:
    """The package paths of the README's "Where things live" tree: indentation (two spaces) gives the parent."""
    section = text.split("## Where things live", 1)[1]
    block = section.split("```", 2)[1]
    found: list[str] = []
    parents: list[str] = []
    for line in block.splitlines():
        m = re.match(r"^( *)(\S+)/ ", line)
        if not m:
            continue
        depth = len(m.group(1)) // 2
        parents = parents[:depth] + [m.group(2)]
        found.append("/".join(parents))
    return sorted(found)


def test_no_package_has_more_than_fifteen_modules_at_its_top_level():
    crowded = {p: n for p in packages() if (n := len(modules_at_top(ROOT / p))) > MOST_MODULES_PER_PACKAGE}
    assert not crowded, f"split these by concern: {crowded}"


def test_robot_side_and_tools_keep_their_top_levels_small():
    for top, most in MOST_TOP_LEVEL_MODULES.items():
        mods = modules_at_top(ROOT / top)
        assert len(mods) <= most, f"{top}/ has {len(mods)} modules beside its sub-packages: {mods}"


def test_no_test_file_repeats_its_folder_in_its_name():
    repeating = []
    for path in (ROOT / "tests").rglob("test_*.py"):
        folder = path.parent.name
        if folder != "tests" and path.stem.startswith(f"test_{folder}_"):
            repeating.append(path.relative_to(ROOT).as_posix())
    assert not repeating, repeating


def test_tests_mirror_the_packages():
    """Every test folder below tests/<package>/ is a package (or a folder of packages) of the project."""
    strays = []
    for folder in (ROOT / "tests").rglob("*"):
        if not folder.is_dir() or folder.name.startswith((".", "__")):
            continue
        rel = folder.relative_to(ROOT / "tests")
        if rel.parts[0] in PACKAGES and not (ROOT / rel).is_dir():
            strays.append(rel.as_posix())
    assert not strays, f"test folders with no package of that name: {strays}"


def test_the_readme_map_names_exactly_the_packages():
    listed = readme_map((ROOT / "README.md").read_text(encoding="utf-8"))
    assert listed == packages(), (f"in the README, not in the tree: {sorted(set(listed) - set(packages()))}; "
                                  f"in the tree, not in the README: {sorted(set(packages()) - set(listed))}")


def test_the_map_reader_follows_indentation():
    text = "## Where things live\n\n```\na/     x\n  b/   y\n    c/ z\n  d/   w\ne/     v\n```\n"
    assert readme_map(text) == ["a", "a/b", "a/b/c", "a/d", "e"]
