"""Where the task domains' demonstration databases live on disk: one folder, one layout.

A teaching session's folder (``mrmc task --db-dir``, the experiments' ``databases/<mode>``,
``mrmc console --demo --db-dir``) holds :class:`~robot_side.mc.DemonstrationDatabase` files::

    corrections_low.mrmcdemo  corrections_medium.mrmcdemo  corrections_high.mrmcdemo
    elaborations.mrmcdemo                       (obstacle avoidance, one file per resolution)
    dribble_corrections.mrmcdemo                (ball dribbling, both decision levels)

Every writer and reader of a task database goes through these names (``ObstacleDatabases``,
``DribbleCorrections``, the console link), so the console's demonstrations and the
experiments' are the same files.

Older folders used a second layout: ``obstacle_correct_<resolution>.demo`` and
``obstacle_elaborate.demo`` (written by the console's robot end) and
``dribble_corrections.demo``. The file format never differed, only the names; an old file
is **converted by renaming it** when its folder is next opened for appending (logged), and
read where it lies when opened read-only. A folder holding both an old and a new file for the
same database is refused: which one is the session's cannot be guessed.
"""

from __future__ import annotations

import logging
from pathlib import Path

from robot_side.mc.demonstrations import DemonstrationFileError
from robot_side.link.task_wire import RESOLUTION_NAMES

log = logging.getLogger(__name__)

EXTENSION = ".mrmcdemo"
OBSTACLE_CORRECTION_FILES: tuple[str, ...] = tuple(f"corrections_{name}{EXTENSION}" for name in RESOLUTION_NAMES)
OBSTACLE_ELABORATION_FILE = f"elaborations{EXTENSION}"
DRIBBLE_CORRECTION_FILE = f"dribble_corrections{EXTENSION}"

# The second layout's name of each file (same format): converted by renaming.
LEGACY_NAMES: dict[str, str] = {
    **{f"corrections_{name}{EXTENSION}": f"obstacle_correct_{name}.demo" for name in RESOLUTION_NAMES},
    OBSTACLE_ELABORATION_FILE: "obstacle_elaborate.demo",
    DRIBBLE_CORRECTION_FILE: "dribble_corrections.demo",
}


def database_paths(folder: str | Path, task: str) -> tuple[tuple[Path, ...], Path | None]:
    """(correction database per resolution, elaboration database or None) of ``task`` in ``folder``."""
    folder = Path(folder)
    if task == "dribble":
        return (folder / DRIBBLE_CORRECTION_FILE,), None
    if task == "obstacle":
        return tuple(folder / n for n in OBSTACLE_CORRECTION_FILES), folder / OBSTACLE_ELABORATION_FILE
    raise ValueError(f"task {task!r}; allowed: ['obstacle', 'dribble']")


def layout_path(path: str | Path, *, readonly: bool) -> Path:
    """The file to open for the layout name ``path``: ``path`` itself, or its old-layout file.

    An old-layout file is renamed to ``path`` (appending) or read where it lies (read-only);
    DemonstrationFileError when both exist. A name outside the layout is returned unchanged.
    """
    path = Path(path)
    old_name = LEGACY_NAMES.get(path.name)
    if old_name is None:
        return path
    old = path.with_name(old_name)
    if not old.exists():
        return path
    if path.exists():
        raise DemonstrationFileError(f"{path.parent}: both {old.name} (old layout) and {path.name} exist; "
                                     f"keep one of them (same format) and reopen")
    if readonly:
        return old
    old.rename(path)
    log.warning("converted %s to the one task-database layout: renamed to %s", old, path.name)
    return path


def has_databases(folder: str | Path, task: str) -> bool:
    """Whether ``folder`` holds any database of ``task`` (either layout)."""
    corr, elab = database_paths(folder, task)
    return any(p.exists() or p.with_name(LEGACY_NAMES[p.name]).exists()
               for p in (*corr, *(() if elab is None else (elab,))))
