"""The recording's sender thread: same .rrd as sending from the tick, in order, failures contained."""

import json
import threading

import numpy as np

from robot_side.config import LogConfig
from robot_side.link.intake import TeacherBatch
from robot_side.recording.columns import ChunkSender, PendingFrames
from robot_side.recording.logger import TickFrame, TickLogger
from tools.logs.reader import read_chunks

T0_NS = 10**12


def _session(path, *, send_thread, ticks=83, correction_space="joint"):
    """Varied frames: missing corrections, NaN joints, no ground truth, no FSRs, a stop, teacher samples."""
    rng = np.random.default_rng(7)
    with TickLogger(LogConfig(send_thread=send_thread), record_path=path, correction_space=correction_space) as lg:
        for k in range(ticks):
            received = k % 3 != 0
            q = rng.normal(size=26) * 0.1
            if k == 20:
                q[3] = np.nan
            lg.log_frame(TickFrame(
                tick=k, t_mono_ns=T0_NS + k * 20_000_000, period_ms=20.0, period_error_ms=0.01 * k,
                tick_work_ms=3.0, logging_ms=0.2, walk_phase=k % 50, sensors_raw=rng.normal(size=7),
                sensors_smoothed=rng.normal(size=7), sensor_mean=rng.normal(size=7), sensor_std=np.ones(7),
                model_action=rng.normal(size=26), command=rng.normal(size=26), measured_joints=q,
                received_values=rng.normal(size=4) if received else None,
                scaled_values=rng.normal(size=4) if received else None, applied_correction=rng.normal(size=4),
                joint_deltas=rng.normal(size=26), received=received, fresh=received, deadman=k % 2 == 0,
                intervening=received, applied=received, fallen=k > 70, counters=(k, 1, 0, 0, 0),
                sample_age_ms=float(k) if received else None, lease_holder=None if k % 4 == 0 else 3,
                stopped=k > 75, stop_holding=k > 76, stopped_by=None if k <= 75 else 9,
                base_position_m=None if k % 6 == 0 else rng.normal(size=3),
                base_rpy_rad=None if k % 6 == 0 else rng.normal(size=3),
                fsr_kg=None if k % 11 == 0 else np.abs(rng.normal(size=8)) * (k % 5 != 0)))
            n = k % 4
            t = T0_NS + k * 20_000_000 - np.arange(n)[::-1] * 1_000_000
            lg.log_teacher(TeacherBatch(t_recv_mono_ns=t, t_send_mono_ns=t, sequence=np.arange(n) + 10 * k,
                                        sender_id=np.full(n, 7), deadman=np.ones(n, bool),
                                        values=rng.normal(size=(n, 4)), admitted=np.arange(n) % 2 == 0), k)
    # After close, which sends everything handed over (inside the block the thread may not have run yet).
    return lg.sender_stats()


def _rows(path):
    """Every per-tick row of every entity, as sorted JSON (row ids aside: they differ per run)."""
    chunks, recovery = read_chunks(path)
    assert not recovery.problems
    rows = {}
    for chunk, batch in chunks:
        if chunk.is_static:
            continue
        table = batch.to_pydict()
        keys = sorted(k for k in table if "RowId" not in k)
        for i in range(batch.num_rows):
            rows.setdefault(chunk.entity_path, []).append(
                json.dumps({k: table[k][i] for k in keys}, sort_keys=True, default=str))
    return {entity: sorted(r) for entity, r in rows.items()}


def test_the_sender_thread_writes_the_same_rows_as_sending_from_the_tick(tmp_path):
    for space in ("joint", "task"):
        threaded = _rows_and_stats(tmp_path / f"thread_{space}.rrd", True, space)
        inline = _rows_and_stats(tmp_path / f"tick_{space}.rrd", False, space)
        assert threaded[0] == inline[0]
        rows = threaded[0]
        # Every tick is in the plots and the body; the optional entities only where they had a row.
        assert len(rows["/robot/flags"]) == 83 and len(rows["/robot/body/support"]) == 83
        assert len(rows["/robot/correction/received"]) == sum(k % 3 != 0 for k in range(83))
        assert len(rows["/robot/body/base"]) == 82  # the NaN-joint frame moves no body
        assert len(rows["/teacher/samples"]) == sum(k % 4 for k in range(83))
        assert threaded[1]["failures"] == 0 and threaded[1]["sent"] > 0


def _rows_and_stats(path, send_thread, space):
    stats = _session(path, send_thread=send_thread, correction_space=space)
    return _rows(path), stats


def test_pending_frames_gives_each_entity_the_frames_since_its_own_last_turn():
    pending = PendingFrames(entities=2)
    for k in range(5):
        pending.append(k)
    assert pending.take(0) == [0, 1, 2, 3, 4]
    pending.trim()  # entity 1 has taken nothing: nothing may be forgotten
    pending.append(5)
    assert pending.take(1) == [0, 1, 2, 3, 4, 5]
    pending.trim()
    pending.append(6)
    assert pending.take(0) == [5, 6] and pending.take(1) == [6]
    pending.trim()
    assert pending.take(0) == [] and pending.take(1) == []


def test_a_failing_send_is_counted_and_the_next_chunks_still_go_out_in_order():
    sender = ChunkSender(threaded=True)
    done, seen = threading.Event(), []
    try:
        def boom():
            raise RuntimeError("sink gone")

        sender.submit(lambda: seen.append(1), boom, lambda: seen.append(2))
        sender.submit(lambda: seen.append(3), done.set)
        assert done.wait(5)
    finally:
        sender.close()
    assert seen == [1, 2, 3]
    assert sender.failures == 1 and sender.sent == 4


def test_close_sends_everything_submitted_before_it():
    sender = ChunkSender(threaded=True)
    seen = []
    gate = threading.Event()
    sender.submit(lambda: gate.wait(5))
    for i in range(200):
        sender.submit(lambda i=i: seen.append(i))
    assert sender.max_backlog >= 1
    gate.set()
    sender.close()
    assert seen == list(range(200))
