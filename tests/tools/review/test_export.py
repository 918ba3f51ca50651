"""mrmc export: a real daemon session as a LeRobot v3.0 dataset and as plain Parquet, read back with Hugging
Face ``datasets`` (as LeRobot loads it) and pyarrow, and checked against the .rrd read by Rerun's reader."""

from __future__ import annotations

import json
import logging
import math

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")
datasets = pytest.importorskip("datasets", reason="the export's tests need Hugging Face datasets (pip install datasets)")

from tools.cli import main as mrmc
from tools.logs.reader import RrdLog, mid_message_cut


def _values(seq):
    # Varying corrections, one channel at exactly zero: zero is a value, not "no correction".
    return (0.02 * math.sin(seq / 15.0), -0.01, 0.015 * math.cos(seq / 9.0), 0.0)


@pytest.fixture(scope="module")
def sessions(tmp_path_factory, taught_session):
    d = tmp_path_factory.mktemp("export")
    one, two = d / "one.rrd", d / "two.rrd"
    taught_session(one, bursts_s=(0.5, 0.4), values=_values)
    taught_session(two, bursts_s=(0.3,), values=_values, sender_id=4)
    return one, two


def _hf_features(info):
    """datasets.Features from info.json's features, the mapping LeRobot's loader applies."""
    out = {}
    for key, ft in info["features"].items():
        if ft["shape"] == [1]:
            out[key] = datasets.Value(ft["dtype"])
        else:
            out[key] = datasets.Sequence(length=ft["shape"][0], feature=datasets.Value(ft["dtype"]))
    return datasets.Features(out)


def _load(root):
    info = json.loads((root / "meta" / "info.json").read_text())
    files = sorted(str(p) for p in (root / "data").glob("*/*.parquet"))
    ds = datasets.Dataset.from_parquet(files, features=_hf_features(info))
    assert ds.features == _hf_features(info)
    return info, ds.with_format("numpy")[:]  # every column as a numpy array


def test_lerobot_export_loads_with_datasets_and_matches_the_rrd(sessions, tmp_path, capsys):
    rrd = sessions[0]
    root = tmp_path / "lerobot"
    assert mrmc(["export", str(rrd), "--format", "lerobot", "-o", str(root), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    info, ds = _load(root)
    assert info["codebase_version"] == "v3.0" and info["fps"] == 50 and info["robot_type"] == "nao"
    assert info["total_episodes"] == 1 and info["total_frames"] == len(ds["index"]) == summary["total_frames"]
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    feats = info["features"]
    assert feats["observation.state"]["shape"] == [33] and feats["observation.state"]["names"][0] == \
        "AccelerometerX_smoothed" and feats["observation.state"]["names"][-1] == "RHand_measured"
    assert feats["action"]["names"][0] == "HeadYaw" and feats["correction.received"]["names"][0] == "C_roll_left"

    raw = RrdLog.load(rrd)
    ticks = raw.index_values("robot/flags")
    assert len(ds["index"]) == len(ticks) == 100
    assert np.array_equal(ds["tick"], ticks) and np.array_equal(ds["frame_index"], np.arange(100))
    assert np.allclose(ds["timestamp"], np.arange(100) / 50.0)
    # The correction columns equal the .rrd's to float32 precision; NaN where no sample arrived.
    rec = raw.series("robot/correction/received")
    got = np.asarray(ds["correction.received"])
    assert got.dtype == np.float32 and got.shape == (100, 4)
    at = np.searchsorted(ticks, rec.index)
    assert np.array_equal(got[at], rec.values.astype(np.float32))
    missing = np.setdiff1d(np.arange(100), at)
    assert len(missing) > 10 and np.isnan(got[missing]).all()
    assert np.count_nonzero(got[at][:, 0]) > 10 and (got[at][:, 3] == 0).all()
    applied = raw.series("robot/correction/applied").values.astype(np.float32)
    assert np.array_equal(ds["correction.applied"], applied) and np.count_nonzero(applied) > 10
    assert np.array_equal(ds["action"], raw.series("robot/action/command").values.astype(np.float32))
    state = np.asarray(ds["observation.state"])
    assert np.array_equal(state[:, :7], raw.series("robot/sensors/smoothed").values.astype(np.float32))
    assert np.array_equal(state[:, 7:], raw.series("robot/joints/measured").values.astype(np.float32))
    flags = raw.series("robot/flags").values
    assert np.array_equal(ds["intervening"], flags[:, 3] > 0.5) and ds["intervening"].sum() > 10
    assert np.array_equal(ds["walk_phase"], np.rint(raw.series("robot/walk/phase").values[:, 0]))

    # The metadata tables, read with pyarrow.
    eps = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert len(eps) == 1 and eps[0]["length"] == 100
    assert (eps[0]["dataset_from_index"], eps[0]["dataset_to_index"]) == (0, 100)
    assert eps[0]["stats/correction.applied/max"] == pytest.approx(np.nanmax(applied, axis=0).tolist())
    tasks = pq.read_table(root / "meta/tasks.parquet").to_pandas()
    assert tasks.index.name == "task" and tasks["task_index"].tolist() == [0] and "walk" in tasks.index[0]
    stats = json.loads((root / "meta/stats.json").read_text())
    assert set(stats["action"]) >= {"min", "max", "mean", "std", "count"} and stats["action"]["count"] == [100]
    assert stats["correction.received"]["max"][0] == pytest.approx(float(np.max(rec.values[:, 0])), rel=1e-6)


def test_two_sessions_are_two_episodes_with_one_running_index(sessions, tmp_path, capsys):
    root = tmp_path / "two"
    assert mrmc(["export", *map(str, sessions), "-o", str(root), "--json"]) == 0
    capsys.readouterr()
    info, ds = _load(root)
    assert info["total_episodes"] == 2 and info["splits"] == {"train": "0:2"}
    assert np.array_equal(ds["index"], np.arange(len(ds["index"])))
    ep = np.asarray(ds["episode_index"])
    assert set(ep.tolist()) == {0, 1} and np.all(np.diff(ep) >= 0)
    rows = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [r["dataset_to_index"] - r["dataset_from_index"] for r in rows] == [r["length"] for r in rows]
    assert rows[1]["dataset_from_index"] == rows[0]["dataset_to_index"] == int((ep == 0).sum())


def test_parquet_export_has_named_columns_and_the_raw_teacher_stream(sessions, tmp_path, capsys):
    rrd = sessions[0]
    out = tmp_path / "pq"
    assert mrmc(["export", str(rrd), "--format", "parquet", "-o", str(out), "--json"]) == 0
    capsys.readouterr()
    frames = pq.read_table(out / "frames.parquet")
    assert frames.num_rows == 100
    for col in ("tick", "time_s", "sensors_smoothed.AngleX", "command.LHipPitch", "measured.RKneePitch",
                "correction_received.C_roll_left", "correction_present", "intervening", "fallen"):
        assert col in frames.column_names, col
    raw = RrdLog.load(rrd)
    samples = pq.read_table(out / "teacher_samples.parquet")
    stream = raw.series("teacher/samples", "teacher_time")
    assert samples.num_rows == len(stream) > 100  # every 1 kHz sample the robot received, not one per tick
    assert np.array_equal(samples.column("C_roll_left").to_numpy(), stream.values[:, 0])
    assert np.array_equal(samples.column("teacher_time_s").to_numpy(), stream.index / 1e9)
    assert samples.column("deadman").to_numpy().all()
    ticks = samples.column("tick").to_numpy()
    assert (ticks >= 0).all() and np.all(np.diff(ticks) >= 0)
    # Hugging Face datasets reads the plain tables too.
    ds = datasets.Dataset.from_parquet(str(out / "frames.parquet"))
    assert len(ds) == 100 and ds.features["correction_present"].dtype == "bool"


def test_a_truncated_session_exports_its_intact_frames_with_a_warning(sessions, tmp_path, caplog, capsys):
    rrd = sessions[0]
    data = rrd.read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(data[: mid_message_cut(data, int(len(data) * 0.7))])
    full_root, cut_root = tmp_path / "full", tmp_path / "cut"
    assert mrmc(["export", str(rrd), "-o", str(full_root)]) == 0
    with caplog.at_level(logging.WARNING):
        assert mrmc(["export", str(cut), "-o", str(cut_root), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert summary["episodes"][0]["damaged"] is True
    assert any(str(cut) in r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING)
    _, full = _load(full_root)
    _, part = _load(cut_root)
    assert 0 < len(part["index"]) < len(full["index"])
    at = np.searchsorted(full["tick"], part["tick"])
    assert np.array_equal(full["tick"][at], part["tick"])
    for key in ("action", "observation.state", "correction.applied"):
        assert np.array_equal(np.asarray(full[key])[at], np.asarray(part[key])), key
    assert np.array_equal(np.asarray(full["correction.received"])[at], np.asarray(part["correction.received"]),
                          equal_nan=True)


def test_not_a_session_is_a_one_line_error(tmp_path, capsys):
    junk = tmp_path / "notes.rrd"
    junk.write_text("not a recording\n")
    assert mrmc(["export", str(junk), "-o", str(tmp_path / "x")]) == 2
    assert mrmc(["export", str(tmp_path / "absent.rrd"), "-o", str(tmp_path / "x")]) == 2
