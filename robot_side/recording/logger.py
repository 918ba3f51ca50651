"""One Rerun frame per control tick (DESIGN.md "data path"), plus the raw teacher stream.

Entity paths (all ``Scalars``; series names are logged once, statically, with ``SeriesLines``):

    robot/timing                [period_ms, period_error_ms, tick_work_ms, logging_ms]
                                (logging_ms is the previous tick's: this one's is not over yet)
    robot/walk/phase            [phase]
    robot/sensors/raw           MODEL_SENSOR_NAMES (7)          as read this tick (robot_side.link.vocabulary)
    robot/sensors/smoothed      MODEL_SENSOR_NAMES (7)          running mean (robot_side.walk.smoothing)
    robot/sensors/band/<name>   [smoothed, mu, mu - sigma, mu + sigma] for AccelerometerX/Y, AngleX/Y
    robot/action/model          (26) the model's command wc(t)
    robot/action/command        (26) the final joint command after safety
    robot/joints/measured       (26) the endpoint's measured joints
    robot/correction/received   (C)  newest fresh sample as received -- ABSENT when there is none
    robot/correction/scaled     (C)  the same after the robot-side gain and clip -- ABSENT likewise
    robot/correction/applied    (4)  signals applied this tick (zeros when none), named as the
                                     correction space's signals (robot_side.link.vocabulary.SIGNAL_NAMES:
                                     joint C_roll_left... in rad; task C_x_left... in m)
    robot/correction/joint_deltas (26) the joint-space deltas applied this tick
    robot/flags                 [received, fresh, deadman, intervening, applied, fallen, policy] as 0/1
                                (applied: a correction changed the command; policy: it came from
                                the autonomous correction policy, not the teacher)
    robot/intake/counters       [accepted, rejected, gaps, reordered, duplicates] (totals)
    robot/intake/sample_age_ms  [age] of the newest sample -- ABSENT until one arrived
    robot/lease                 [holder_id] the sender holding the control lease, -1 for none
    robot/stop                  [stopped, holding, stopped_by]: the emergency stop latched (0/1),
                                the safe posture held this tick for it (0/1: also while waiting
                                for an E-stop endpoint), the sender that stopped it (-1: none)
    teacher/samples             (n, C + 3) per tick via one send_columns: the C channel values
                                as received, then deadman as 0/1, the sample's sender_id, and
                                admitted as 0/1 (0: refused, not_lease_holder); on
                                "teacher_time" and "tick"
    robot/session               static: start_mono_ns (the "time" origin), AnyValues
    robot/body/...              the Nao in 3D: URDF, joint transforms, base pose, support foot,
                                correction arrows (robot_side.recording.body_log; ``[log] body = false`` leaves it out)

Timelines: "tick" (sequence = tick index) and "time" (duration since the session's first
tick on the monotonic clock); the teacher samples use "teacher_time" (receipt time, same
origin). "No correction" (an absent row) and "correction = 0" (a row of zeros) stay apart.

Cost: a Python ``rr.log`` call costs ~30 us and a ``send_columns`` 0.3-1 ms whatever its row
count, so rows are buffered per entity and each entity is sent as one column chunk every
``[log] batch_ticks`` ticks, the entities' turns spread round-robin over the ticks. The tick
only appends its rows; building and sending the chunks is done by a thread of its own
(robot_side.recording.columns.ChunkSender, in hand-over order, while the tick thread sleeps).
Every tick still has its own row on the "tick" timeline; a live viewer sees the data
``batch_ticks`` periods late. ``close()`` sends what is left.

A recording is only created when it has a sink (a file, a spawned or a connected viewer, a
served web viewer: robot_side.recording.viewer): a sink-less ``RecordingStream`` buffers in RAM without
bound.

Crash safety: besides the column batching above, the stream is flushed to the file every
``[log] file_flush_s`` (a non-blocking ``flush``), so a SIGKILLed daemon's .rrd holds every
tick up to about ``batch_ticks`` periods + ``file_flush_s`` before the kill (the file then has
no footer, and its last message may be cut short: a reader keeps the whole messages before
it). The disk's free space is checked at start and every few seconds
(``robot_side.recording.disk_space``): below ``min_free_disk_mb`` the recording stops cleanly
(:attr:`TickLogger.stopped_reason`) and the robot loop goes on.
"""

from __future__ import annotations

import functools
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Callable
from typing import Any

import numpy as np

from robot_side.recording.body_log import BodyLog
from robot_side.config import LogConfig
from robot_side.recording.disk_space import DiskSpaceCheck
from robot_side.link.intake import TeacherBatch
from robot_side.recording.columns import ChunkSender, PendingFrames, Rows, time_columns
from robot_side.nao_model.body import BODY_JOINT_NAMES
from robot_side.recording.allocator import set_purge_delay
from robot_side.recording.viewer import LiveSinks, ViewerOptions, live_sinks
from robot_side.link.vocabulary import MODEL_SENSOR_NAMES, signal_names

log = logging.getLogger(__name__)

TIMING_SERIES = ("period_ms", "period_error_ms", "tick_work_ms", "logging_ms")
FLAG_SERIES = ("received", "fresh", "deadman", "intervening", "applied", "fallen", "policy")
LEASE_SERIES = ("holder_id",)
STOP_SERIES = ("stopped", "holding", "stopped_by")
TEACHER_EXTRA_SERIES = ("deadman", "sender_id", "admitted")
COUNTER_SERIES = ("accepted", "rejected", "gaps", "reordered", "duplicates")
BAND_SENSORS = ("AccelerometerX", "AccelerometerY", "AngleX", "AngleY")
BAND_SERIES = ("smoothed", "model mean", "mean - std", "mean + std")
_FLUSH_TIMEOUT_S = 3.0
_BAND_INDEX = tuple(MODEL_SENSOR_NAMES.index(s) for s in BAND_SENSORS)


@dataclass(frozen=True)
class TickFrame:
    """Everything one tick logs (see the module docstring for where each goes)."""

    tick: int
    t_mono_ns: int
    period_ms: float
    period_error_ms: float
    tick_work_ms: float
    logging_ms: float
    walk_phase: int
    sensors_raw: np.ndarray
    sensors_smoothed: np.ndarray
    sensor_mean: np.ndarray
    sensor_std: np.ndarray
    model_action: np.ndarray
    command: np.ndarray
    measured_joints: np.ndarray
    received_values: np.ndarray | None
    scaled_values: np.ndarray | None
    applied_correction: np.ndarray
    joint_deltas: np.ndarray
    received: bool
    fresh: bool
    deadman: bool
    intervening: bool
    applied: bool
    fallen: bool
    counters: tuple[int, int, int, int, int]
    sample_age_ms: float | None
    policy_applied: bool = False
    lease_holder: int | None = None
    stopped: bool = False
    stop_holding: bool = False
    stopped_by: int | None = None
    # For the 3D body (robot_side.recording.body_log): the torso's world pose where the endpoint knows it
    # (simulation ground truth; None: from the torso angles) and the FSRs (support foot).
    base_position_m: np.ndarray | None = None
    base_rpy_rad: np.ndarray | None = None
    fsr_kg: np.ndarray | None = None


def _band(i: int) -> Callable[[TickFrame], Any]:
    def row(f: TickFrame) -> Any:
        mu, sd = f.sensor_mean[i], f.sensor_std[i]
        return (f.sensors_smoothed[i], mu, mu - sd, mu + sd)
    return row


def _flags(f: TickFrame) -> Any:
    return (float(f.received), float(f.fresh), float(f.deadman), float(f.intervening), float(f.applied),
            float(f.fallen), float(f.policy_applied))


def _stop(f: TickFrame) -> Any:
    return (float(f.stopped), float(f.stop_holding), -1.0 if f.stopped_by is None else float(f.stopped_by))


# Each scalar entity and its row of a frame (None: no row this tick, e.g. no correction received).
SCALAR_ENTITIES: tuple[tuple[str, Callable[[TickFrame], Any]], ...] = (
    ("robot/timing", lambda f: (f.period_ms, f.period_error_ms, f.tick_work_ms, f.logging_ms)),
    ("robot/walk/phase", lambda f: (float(f.walk_phase),)),
    ("robot/sensors/raw", lambda f: f.sensors_raw),
    ("robot/sensors/smoothed", lambda f: f.sensors_smoothed),
    *((f"robot/sensors/band/{name}", _band(i)) for name, i in zip(BAND_SENSORS, _BAND_INDEX)),
    ("robot/action/model", lambda f: f.model_action),
    ("robot/action/command", lambda f: f.command),
    ("robot/joints/measured", lambda f: f.measured_joints),
    ("robot/correction/received", lambda f: f.received_values),
    ("robot/correction/scaled", lambda f: f.scaled_values),
    ("robot/correction/applied", lambda f: f.applied_correction),
    ("robot/correction/joint_deltas", lambda f: f.joint_deltas),
    ("robot/flags", _flags),
    ("robot/intake/counters", lambda f: tuple(float(c) for c in f.counters)),
    ("robot/lease", lambda f: (-1.0 if f.lease_holder is None else float(f.lease_holder),)),
    ("robot/stop", _stop),
    ("robot/intake/sample_age_ms", lambda f: None if f.sample_age_ms is None else (f.sample_age_ms,)),
)


class TickLogger:
    """Writes tick frames to an .rrd and/or a viewer; a no-op when it has no sink."""

    def __init__(
        self,
        config: LogConfig,
        *,
        record_path: str | Path | None = None,
        viewer: ViewerOptions = ViewerOptions(),
        recording_name: str | None = None,
        correction_space: str = "joint",
    ) -> None:
        self.config = config
        self.record_path = Path(record_path) if record_path is not None else None
        # The correction series are named by the space's signals (robot_side.link.vocabulary).
        self.channel_names = signal_names(correction_space)
        self.enabled = bool(record_path is not None or viewer.any)
        self._t0_ns: int | None = None
        self.frames = 0
        self.teacher_samples = 0
        self._rec = None
        self._live: LiveSinks | None = None  # the live viewers' sinks and the web viewer process
        self._batch_ticks = config.batch_ticks
        self._teacher: list[tuple[int, int, TeacherBatch]] = []  # (tick, time origin, batch)
        self._sender: ChunkSender | None = None
        # Per turn (tick % batch_ticks): the entities (their PendingFrames numbers) sent on it.
        self._sends: list[Callable[[list[tuple[int, TickFrame]]], None]] = []
        self._turns: dict[int, list[int]] = {}
        self._pending: PendingFrames | None = None
        self._body: BodyLog | None = None
        self.stopped_reason: str | None = None
        # The purge setting of Rerun's native allocator in effect (robot_side.recording.allocator).
        self.native_allocator: dict[str, object] = {}
        self._disk: DiskSpaceCheck | None = None
        self._next_flush_s = 0.0
        if self.record_path is not None:
            self._disk = DiskSpaceCheck(self.record_path, config.min_free_disk_mb, config.warn_free_disk_mb)
            reason = self._disk.check(time.monotonic())
            if reason is not None:
                # Not recording is better than a robot loop that dies on a full disk.
                log.error("not recording to %s: %s", self.record_path, reason)
                self.stopped_reason = reason
                self.record_path = None
                self._disk = None
                self.enabled = viewer.any
        if not self.enabled:
            return
        self.native_allocator = set_purge_delay(config.allocator_purge_delay_ms)  # before rerun loads
        # Rerun's FileSink warns on every run that a file without a footer is slower to open:
        # leaving it out is this project's choice (LogConfig.write_footer says why), so its
        # Rust log (read from RUST_LOG when the library first logs) keeps that one quiet; a
        # RUST_LOG the person set wins.
        os.environ.setdefault("RUST_LOG", "warn,re_log_encoding::rrd::file_sink=error")
        import rerun as rr

        from robot_side.recording.blueprint import default_blueprint

        self._rr = rr
        self._rec = rr.RecordingStream(
            config.application_id,
            batcher_config=rr.ChunkBatcherConfig(
                flush_tick=config.flush_tick_s, flush_num_bytes=config.flush_num_bytes
            ),
        )
        blueprint = default_blueprint(correction_space)
        sinks = []
        if self.record_path is not None:
            self.record_path.parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(self.record_path), write_footer=config.write_footer))
        self._live = live_sinks(rr, viewer)
        sinks.extend(self._live.sinks)
        if not sinks:
            # Every viewer asked for was unavailable (no display for --spawn) and no file: log nothing.
            self.enabled = False
            self._rec = None
            return
        self._rec.set_sinks(*sinks, default_blueprint=blueprint)
        if recording_name:
            self._rec.send_recording_name(recording_name)
        self._log_static()
        self._sender = ChunkSender(threaded=config.send_thread)
        self._sends = [functools.partial(self._send_scalars, path, row) for path, row in SCALAR_ENTITIES]
        if config.body:
            self._body = BodyLog(rr, self._rec, correction_space=correction_space)
            self._sends.extend(self._body.sends)
        # Turn 0 is the teacher stream's; the entities take the next turns in order.
        for i in range(len(self._sends)):
            self._turns.setdefault((i + 1) % self._batch_ticks, []).append(i)
        self._pending = PendingFrames(len(self._sends))

    def _log_static(self) -> None:
        rr, rec = self._rr, self._rec
        assert rec is not None
        named = {
            "robot/timing": TIMING_SERIES,
            "robot/walk/phase": ("phase",),
            "robot/sensors/raw": MODEL_SENSOR_NAMES,
            "robot/sensors/smoothed": MODEL_SENSOR_NAMES,
            "robot/action/model": BODY_JOINT_NAMES,
            "robot/action/command": BODY_JOINT_NAMES,
            "robot/joints/measured": BODY_JOINT_NAMES,
            "robot/correction/received": self.channel_names,
            "robot/correction/scaled": self.channel_names,
            "robot/correction/applied": self.channel_names,
            "robot/correction/joint_deltas": BODY_JOINT_NAMES,
            "robot/flags": FLAG_SERIES,
            "robot/intake/counters": COUNTER_SERIES,
            "robot/intake/sample_age_ms": ("sample_age_ms",),
            "robot/lease": LEASE_SERIES,
            "robot/stop": STOP_SERIES,
            "teacher/samples": (*self.channel_names, *TEACHER_EXTRA_SERIES),
        }
        for name in BAND_SENSORS:
            named[f"robot/sensors/band/{name}"] = BAND_SERIES
        for path, names in named.items():
            rec.log(path, rr.SeriesLines(names=list(names)), static=True)

    def __enter__(self) -> TickLogger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def log_frame(self, frame: TickFrame) -> None:
        """Hand this tick's frame over; each entity's rows are picked out of it on the sender's thread."""
        if self._rec is None:
            return
        if self._t0_ns is None:
            self._t0_ns = frame.t_mono_ns
            self._rec.log("robot/session", self._rr.AnyValues(start_mono_ns=frame.t_mono_ns), static=True)
        self._pending.append((frame.t_mono_ns - self._t0_ns, frame))
        self.frames += 1
        self._tick_done(frame.tick)

    def _tick_done(self, tick: int) -> None:
        turn = tick % self._batch_ticks
        jobs = [functools.partial(self._sends[i], self._pending.take(i)) for i in self._turns.get(turn, ())]
        if turn == 0 and self._teacher:
            jobs.append(functools.partial(self._send_teacher, self._teacher))
            self._teacher = []
        self._pending.trim()
        if self.record_path is not None:
            now = time.monotonic()
            if now >= self._next_flush_s:
                self._next_flush_s = now + self.config.file_flush_s
                # After the chunks handed over before it; started, not waited for (crash safety, see above).
                jobs.append(functools.partial(self._rec.flush, timeout_sec=0.0))
            if self._disk is not None and (reason := self._disk.check(now)) is not None:
                self._hand_over(jobs)
                self.stop_recording(reason)
                return
        self._hand_over(jobs)

    def _hand_over(self, jobs: list[Callable[[], None]]) -> None:
        """One hand-over a tick at most (each wakes the sender's thread)."""
        if jobs:
            self._sender.submit(*jobs)

    def sender_stats(self) -> dict[str, Any]:
        """The sender thread's counts, the durations of its last sends (ms) and the native allocator's
        purge setting in effect, for the summary and benches."""
        s = self._sender
        counts = ({"sent": 0, "failures": 0, "max_backlog": 0, "send_ms": []} if s is None else
                  {"sent": s.sent, "failures": s.failures, "max_backlog": s.max_backlog, "send_ms": list(s.send_ms)})
        return {**counts, "native_allocator": self.native_allocator}

    def stop_recording(self, reason: str) -> None:
        """End the recording now, keeping what it holds (e.g. the disk is nearly full)."""
        log.error("recording stopped at frame %d: %s; the robot loop goes on", self.frames, reason)
        self.stopped_reason = reason
        self.close()

    def _send_scalars(self, path: str, row: Callable[[TickFrame], Any], frames: list[tuple[int, TickFrame]]) -> None:
        """One scalar entity's rows of ``frames`` as one column chunk (on the sender's thread)."""
        rows = Rows(frames, row)
        if not rows:
            return
        self._rec.send_columns(path, indexes=time_columns(self._rr, rows.ticks, rows.t_ns),
                               columns=self._rr.Scalars.columns(scalars=np.asarray(rows.rows, dtype=float)))

    def log_teacher(self, batch: TeacherBatch, tick: int) -> None:
        """The raw samples of one tick: values, deadman, sender_id, admitted, on the receipt-time timeline."""
        n = len(batch)
        if self._rec is None or n == 0 or not self.config.teacher_samples:
            return
        t0 = self._t0_ns if self._t0_ns is not None else int(batch.t_recv_mono_ns[0])
        self._teacher.append((tick, t0, batch))
        self.teacher_samples += n

    def _send_teacher(self, batches: list[tuple[int, int, TeacherBatch]]) -> None:
        rr = self._rr
        t_ns = np.concatenate([b.t_recv_mono_ns - t0 for _, t0, b in batches])
        ticks = np.concatenate([np.full(len(b), tick, dtype=np.int64) for tick, _, b in batches])
        samples = np.vstack([_teacher_rows(b) for _, _, b in batches])
        self._rec.send_columns(
            "teacher/samples",
            indexes=[
                rr.TimeColumn("teacher_time", duration=t_ns.astype("timedelta64[ns]")),
                rr.TimeColumn("tick", sequence=ticks),
            ],
            columns=rr.Scalars.columns(scalars=samples),
        )

    def close(self) -> None:
        rec = self._rec
        if rec is None:
            return
        t0 = time.perf_counter()
        try:
            jobs = [functools.partial(send, self._pending.take(i)) for i, send in enumerate(self._sends)]
            if self._teacher:
                jobs.append(functools.partial(self._send_teacher, self._teacher))
                self._teacher = []
            self._hand_over(jobs)
            self._sender.close()
            # Bounded: an unreachable viewer would otherwise block the exit forever.
            rec.flush(timeout_sec=_FLUSH_TIMEOUT_S)
        except RuntimeError as exc:
            log.error("rerun recording not fully flushed within %.0f s: %s", _FLUSH_TIMEOUT_S, exc)
        finally:
            self._rec = None
            if self._body is not None:
                self._body.close()
                self._body = None
            # Disconnecting finishes the file sink (footer) so the .rrd is complete on return.
            rec.disconnect()
            if self._live is not None:
                self._live.close()
                self._live = None
        log.debug("rerun recording closed in %.1f ms", (time.perf_counter() - t0) * 1e3)


def _teacher_rows(batch: TeacherBatch) -> np.ndarray:
    """(n, C + 3): the channel values, then deadman, sender_id and admitted as floats."""
    n = len(batch)
    admitted = batch.admitted if batch.admitted is not None else np.ones(n, dtype=bool)
    return np.hstack([batch.values, batch.deadman.astype(float).reshape(n, 1),
                      batch.sender_id.astype(float).reshape(n, 1), admitted.astype(float).reshape(n, 1)])
