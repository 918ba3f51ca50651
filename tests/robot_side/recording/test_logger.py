"""TickLogger writes one frame per tick to a real .rrd; read back with tools.logs.reader."""

import time

import numpy as np
import pytest

from robot_side.config import LogConfig
from robot_side.link.intake import TeacherBatch
from robot_side.recording.logger import FLAG_SERIES, TickFrame, TickLogger
from tools.logs.reader import RrdLog


def _frame(k, t_ns, received):
    vals = np.array([0.01 * k, 0.0, 0.0, 0.0]) if received else None
    return TickFrame(
        tick=k, t_mono_ns=t_ns, period_ms=20.0, period_error_ms=0.0, tick_work_ms=0.5, logging_ms=0.5,
        walk_phase=k % 52, sensors_raw=np.full(7, float(k)), sensors_smoothed=np.full(7, k - 0.5),
        sensor_mean=np.zeros(7), sensor_std=np.ones(7), model_action=np.zeros(26), command=np.full(26, 0.1),
        measured_joints=np.full(26, 0.2), received_values=vals, scaled_values=vals,
        applied_correction=vals if received else np.zeros(4), joint_deltas=np.zeros(26),
        received=received, fresh=received, deadman=received, intervening=received, applied=received,
        fallen=False, counters=(k, 0, 0, 0, 0), sample_age_ms=1.0 if received else None,
    )


def test_frames_round_trip_and_no_correction_stays_absent(tmp_path):
    path = tmp_path / "frames.rrd"
    t0 = time.monotonic_ns()
    with TickLogger(LogConfig(), record_path=path) as logger:
        for k in range(30):
            t = t0 + k * 20_000_000
            logger.log_frame(_frame(k, t, received=(k % 3 == 0)))
            n = 4
            batch = TeacherBatch(
                t_recv_mono_ns=t - np.arange(n)[::-1] * 5_000_000, t_send_mono_ns=np.zeros(n, np.int64),
                sequence=np.arange(n) + 4 * k, sender_id=np.array([1, 1, 0xFFFFFFFE, 1], np.int64),
                deadman=np.array([1, 1, 0, 1], bool), values=np.full((n, 4), float(k)),
                admitted=np.array([1, 1, 0, 1], bool),
            )
            logger.log_teacher(batch, k)
    log = RrdLog.load(path)
    flags = log.series("robot/flags")
    assert flags.index.tolist() == list(range(30))
    intervening = flags.values[:, FLAG_SERIES.index("intervening")]
    assert intervening.tolist() == [1.0 if k % 3 == 0 else 0.0 for k in range(30)]
    received = log.series("robot/correction/received")
    assert received.index.tolist() == list(range(0, 30, 3))  # absent, not zero, on the other ticks
    assert received.values[:, 0] == pytest.approx([0.01 * k for k in range(0, 30, 3)])
    applied = log.series("robot/correction/applied")
    assert len(applied) == 30 and applied.values[1].tolist() == [0.0] * 4  # zero, present
    assert log.series("robot/sensors/raw").values.shape == (30, 7)
    assert log.series("robot/action/command").values.shape == (30, 26)
    teacher = log.series("teacher/samples", index="teacher_time")
    assert len(teacher) == 120 and teacher.values.shape == (120, 7)
    assert np.all(np.diff(teacher.index) >= 0)
    assert teacher.values[:4, 4].tolist() == [1.0, 1.0, 0.0, 1.0]  # the deadman column
    # Each raw sample keeps its sender (a u32, exact) and whether the lease admitted it.
    assert teacher.values[:4, 5].tolist() == [1.0, 1.0, float(0xFFFFFFFE), 1.0]
    assert teacher.values[:4, 6].tolist() == [1.0, 1.0, 0.0, 1.0]
    # The teacher's receipt-time timeline shares the "time" origin: tick 1's samples end at 20 ms.
    assert teacher.index[7] == 20_000_000
    assert log.series("teacher/samples", index="tick").index[:8].tolist() == [0] * 4 + [1] * 4


def test_no_sink_no_recording(tmp_path):
    logger = TickLogger(LogConfig())
    assert not logger.enabled
    logger.log_frame(_frame(0, time.monotonic_ns(), True))
    logger.close()
    assert list(tmp_path.iterdir()) == []
