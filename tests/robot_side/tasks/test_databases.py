"""One on-disk layout for the task databases; folders of the old layout keep loading."""

import numpy as np
import pytest

from robot_side.mc import CORRECT, ELABORATE, DemonstrationDatabase
from robot_side.mc.demonstrations import DemonstrationFileError
from robot_side.tasks.console_link import open_task_databases
from robot_side.tasks.databases import (
    DRIBBLE_CORRECTION_FILE,
    OBSTACLE_CORRECTION_FILES,
    OBSTACLE_ELABORATION_FILE,
    database_paths,
    has_databases,
)
from robot_side.tasks.dribble.correction import DribbleCorrections
from robot_side.tasks.obstacle.arbitrator import ObstacleDatabases


def _old_obstacle_folder(folder):
    """What the console's robot end wrote before: obstacle_correct_<r>.demo, obstacle_elaborate.demo
    (all four files, as it opened them all)."""
    for name in ("low", "high"):
        DemonstrationDatabase(folder / f"obstacle_correct_{name}.demo", meta={"domain": "obstacle"}).close()
    with DemonstrationDatabase(folder / "obstacle_correct_medium.demo", meta={"domain": "obstacle"}) as db:
        db.append(state=np.zeros(10), action=[3.0], resolution=1, kind=CORRECT, session="old", tick=7)
    with DemonstrationDatabase(folder / "obstacle_elaborate.demo", meta={"domain": "obstacle"}) as db:
        db.append(state=np.ones(32), action=None, resolution=0, kind=ELABORATE, session="old", tick=8)


def test_the_console_link_and_the_experiments_write_the_same_files(tmp_path):
    with open_task_databases(tmp_path, "obstacle") as dbs:
        dbs.corrections[2].append(state=np.zeros(32), action=[0.1, 50.0], resolution=2, kind=CORRECT, session="c")
    with open_task_databases(tmp_path / "d", "dribble") as dbs:
        assert dbs.elaborations is None
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == sorted(
        [*OBSTACLE_CORRECTION_FILES, OBSTACLE_ELABORATION_FILE])
    assert [p.name for p in (tmp_path / "d").iterdir()] == [DRIBBLE_CORRECTION_FILE]
    with ObstacleDatabases(tmp_path, readonly=True) as dbs:
        assert dbs.counts()["correct_high"] == 1
        assert dbs.corrections[2].meta["resolution"] == "high" and dbs.corrections[2].meta["action_names"]


def test_an_old_layout_folder_is_converted_by_renaming_when_opened_for_appending(tmp_path, caplog):
    _old_obstacle_folder(tmp_path)
    assert has_databases(tmp_path, "obstacle")
    with ObstacleDatabases(tmp_path) as dbs:
        assert dbs.counts() == {"correct_low": 0, "correct_medium": 1, "correct_high": 0,
                                "elaborate_low": 1, "elaborate_medium": 0, "elaborate_high": 0}
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted([*OBSTACLE_CORRECTION_FILES, OBSTACLE_ELABORATION_FILE])
    assert "converted" in caplog.text and "obstacle_correct_medium.demo" in caplog.text
    rec = DemonstrationDatabase.load(tmp_path / "corrections_medium.mrmcdemo").query()
    assert rec.session.tolist() == ["old"] and rec.tick.tolist() == [7]


def test_an_old_layout_folder_opened_read_only_is_read_where_it_lies(tmp_path):
    _old_obstacle_folder(tmp_path)
    with ObstacleDatabases(tmp_path, readonly=True) as dbs:
        assert dbs.counts()["correct_medium"] == 1 and dbs.counts()["elaborate_low"] == 1
    assert (tmp_path / "obstacle_correct_medium.demo").exists()
    assert not (tmp_path / "corrections_medium.mrmcdemo").exists()


def test_an_old_dribble_database_keeps_its_corrections(tmp_path):
    old = tmp_path / "dribble_corrections.demo"
    with DemonstrationDatabase(old, meta={"domain": "dribble"}) as db:
        db.append(state=np.zeros(30), action=[0.0, -1.0], resolution=0, kind=CORRECT, session="old")
    (path,), _ = database_paths(tmp_path, "dribble")
    with DribbleCorrections.open(path, session="new") as c:
        assert c.counts() == {"action": 1, "direction": 0}
    assert path.exists() and not old.exists()


def test_both_layouts_in_one_folder_is_refused_naming_both(tmp_path):
    _old_obstacle_folder(tmp_path)
    with DemonstrationDatabase(tmp_path / "corrections_medium.mrmcdemo", meta={}) as db:
        db.append(state=np.zeros(10), action=[1.0], resolution=1, kind=CORRECT, session="new")
    with pytest.raises(DemonstrationFileError, match="obstacle_correct_medium.demo.*corrections_medium.mrmcdemo"):
        ObstacleDatabases(tmp_path)
    # Nothing was renamed or lost.
    assert (tmp_path / "obstacle_correct_medium.demo").exists()
    assert len(DemonstrationDatabase.load(tmp_path / "corrections_medium.mrmcdemo")) == 1
