"""`mrmc demo --seconds 20`: the main job end to end, its .rrd read back frame by frame."""

import json
import subprocess
import sys

import numpy as np

from robot_side.recording.logger import FLAG_SERIES
from tools.logs.reader import RrdLog


def test_demo_20_s_records_1000_tick_frames_with_corrections(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "tools.cli", "demo", "--seconds", "20", "--out", str(tmp_path), "--json"],
        capture_output=True, text=True, timeout=180,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    # Silence by default: none of the libraries' understood noise, no timestamps; each line says whose it is.
    for noise in ("write_footer", "pybullet build time", "SIGINT, stopping", "WARN", " INFO"):
        assert noise not in out.stderr, (noise, out.stderr[-2000:])
    assert all(line.startswith(("mrmc demo: ", "mrmc teleop: ")) for line in out.stderr.splitlines()), out.stderr
    result = json.loads(out.stdout)
    assert result["details"]["rejected_text"].startswith(str(result["details"]["rejected"]))
    assert set(result) >= {"rrd", "ticks", "overruns", "corrected_ticks", "distance_m"}
    assert result["ticks"] == 1000
    assert result["corrected_ticks"] > 0
    log = RrdLog.load(result["rrd"])
    phase = log.series("robot/walk/phase")
    assert abs(len(phase) - 1000) <= 20
    assert np.all(np.diff(phase.index) == 1), "one frame per tick, none missing"
    applied = log.series("robot/correction/applied")
    nonzero = np.any(np.abs(applied.values) > 1e-9, axis=1)
    assert nonzero.sum() > 0
    flags = log.series("robot/flags")
    intervening = flags.values[:, FLAG_SERIES.index("intervening")] > 0.5
    # A correction is only ever applied while the teacher intervenes.
    same = np.intersect1d(applied.index[nonzero], flags.index[~intervening])
    assert same.size == 0
    # The simulated Nao walked forward on its model.
    assert result["distance_m"] is not None and result["distance_m"] > 0.5
    # Exported as a LeRobot dataset: 1000 frames (+-2 %), loaded by Hugging Face datasets, the
    # correction columns equal to the .rrd's to float32 precision, some of them non-zero.
    import datasets

    assert subprocess.run([sys.executable, "-m", "tools.cli", "export", result["rrd"], "--format", "lerobot",
                           "-o", str(tmp_path / "lerobot")], capture_output=True, timeout=120).returncode == 0
    ds = datasets.Dataset.from_parquet(str(tmp_path / "lerobot/data/chunk-000/file-000.parquet"))
    frames = ds.with_format("numpy")[:]
    assert abs(len(ds) - 1000) <= 20
    at = np.searchsorted(frames["tick"], applied.index)
    assert np.array_equal(np.stack(frames["correction.applied"])[at], applied.values.astype(np.float32))
    received = log.series("robot/correction/received")
    got = np.stack(frames["correction.received"])
    assert np.array_equal(got[np.searchsorted(frames["tick"], received.index)], received.values.astype(np.float32))
    assert np.count_nonzero(np.nan_to_num(got)) > 0
