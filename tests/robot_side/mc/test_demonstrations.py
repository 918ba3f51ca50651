"""The append-only demonstration database: persistence, stamps, queries, torn-tail recovery."""

import logging

import numpy as np
import pytest

from robot_side.mc import (
    CORRECT,
    ELABORATE,
    DemonstrationDatabase,
    DemonstrationFileError,
)


def _fill(db, n=10, session="s1"):
    states = np.arange(n * 3, dtype=float).reshape(n, 3)
    actions = -np.arange(n * 4, dtype=float).reshape(n, 4)
    db.append_many(states, actions, resolution=0, kind=CORRECT, session=session,
                   t_ns=np.arange(n) * 20_000_000, tick=np.arange(n))
    return states, actions


def test_round_trip_with_stamps_and_queries(tmp_path):
    path = tmp_path / "demos.mrmcdemo"
    with DemonstrationDatabase(path, meta={"domain": "test"}) as db:
        states, actions = _fill(db)
        db.append(state=[9.0, 8.0], action=None, resolution=1, kind=ELABORATE, session="s2", t_ns=5, tick=7)
        assert len(db) == 11
    db = DemonstrationDatabase.load(path)
    assert db.meta == {"domain": "test"} and db.warning is None
    assert len(db) == 11 and db.resolutions() == [0, 1] and db.sessions() == ["s1", "s2"]
    c = db.query(resolution=0, kind=CORRECT)
    np.testing.assert_array_equal(c.states, states)
    np.testing.assert_array_equal(c.actions, actions)
    np.testing.assert_array_equal(c.tick, np.arange(10))
    assert c.t_ns[3] == 60_000_000 and set(c.session) == {"s1"}
    e = db.query(kind=ELABORATE)
    assert len(e) == 1 and e.resolution[0] == 1 and e.actions.shape == (1, 0) and e.tick[0] == 7
    assert len(db.query(session="nobody")) == 0
    with pytest.raises(ValueError, match="widths"):
        db.query()  # two shapes mixed


def test_appending_never_rewrites_earlier_records(tmp_path):
    path = tmp_path / "d.mrmcdemo"
    with DemonstrationDatabase(path) as db:
        _fill(db, 5)
    before = path.read_bytes()
    with DemonstrationDatabase(path) as db:
        assert len(db) == 5
        _fill(db, 3, session="later")
    after = path.read_bytes()
    assert after[: len(before)] == before and len(after) > len(before)
    assert len(DemonstrationDatabase.load(path)) == 8


def test_torn_last_record_is_skipped_with_a_warning_and_nothing_else_lost(tmp_path, caplog):
    path = tmp_path / "d.mrmcdemo"
    with DemonstrationDatabase(path) as db:
        states, _ = _fill(db, 6)
    data = path.read_bytes()
    path.write_bytes(data[:-7])  # the writer died inside the last record
    with caplog.at_level(logging.WARNING):
        db = DemonstrationDatabase.load(path)
    assert len(db) == 5 and "torn last record" in db.warning
    assert any("torn" in r.message for r in caplog.records)
    np.testing.assert_array_equal(db.query().states, states[:5])
    # Opening for append cuts the torn tail off; new records are readable after the old ones.
    with DemonstrationDatabase(path) as db:
        db.append(state=[1.0, 2.0, 3.0], action=[0.0] * 4, session="s9")
    db = DemonstrationDatabase.load(path)
    assert db.warning is None and len(db) == 6 and db.query().session[-1] == "s9"


def test_damage_inside_the_file_stops_the_read_and_refuses_append(tmp_path):
    path = tmp_path / "d.mrmcdemo"
    with DemonstrationDatabase(path) as db:
        _fill(db, 4)
    data = bytearray(path.read_bytes())
    data[-120] ^= 0xFF  # inside the third record's payload (each record is 96 bytes + header)
    path.write_bytes(bytes(data))
    db = DemonstrationDatabase.load(path)
    assert db.warning is not None and "damaged" in db.warning and len(db) < 4
    with pytest.raises(DemonstrationFileError, match="damaged"):
        DemonstrationDatabase(path)


def test_bad_files_and_arguments(tmp_path):
    bad = tmp_path / "x.mrmcdemo"
    bad.write_bytes(b"not a database at all")
    with pytest.raises(DemonstrationFileError, match="magic"):
        DemonstrationDatabase.load(bad)
    with pytest.raises(DemonstrationFileError, match="no such"):
        DemonstrationDatabase.load(tmp_path / "missing")
    with DemonstrationDatabase(tmp_path / "ok") as db:
        with pytest.raises(ValueError):
            db.append(state=[1.0], action=[1.0], kind="guess")
        with pytest.raises(ValueError):
            db.append(state=[np.nan], action=[1.0])
    ro = DemonstrationDatabase.load(tmp_path / "ok")
    with pytest.raises(DemonstrationFileError):
        ro.append(state=[1.0], action=[1.0])
