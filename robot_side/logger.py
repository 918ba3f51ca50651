"""One Rerun frame per control tick (DESIGN.md "data path"), plus the raw teacher stream.

Entity paths (all ``Scalars``; series names are logged once, statically, with ``SeriesLines``):

    robot/timing                [period_ms, period_error_ms, tick_work_ms, logging_ms]
                                (logging_ms is the previous tick's: this one's is not over yet)
    robot/walk/phase            [phase]
    robot/sensors/raw           MODEL_SENSOR_NAMES (7)          as read this tick (robot_side.vocabulary)
    robot/sensors/smoothed      MODEL_SENSOR_NAMES (7)          running mean (robot_side.smoothing)
    robot/sensors/band/<name>   [smoothed, mu, mu - sigma, mu + sigma] for AccelerometerX/Y, AngleX/Y
    robot/action/model          (26) the model's command wc(t)
    robot/action/command        (26) the final joint command after safety
    robot/joints/measured       (26) the endpoint's measured joints
    robot/correction/received   (C)  newest fresh sample as received -- ABSENT when there is none
    robot/correction/scaled     (C)  the same after the robot-side gain and clip -- ABSENT likewise
    robot/correction/applied    (4)  signals applied this tick (zeros when none), named as the
                                     correction space's signals (robot_side.vocabulary.SIGNAL_NAMES:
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
                                correction arrows (robot_side.body_log; ``[log] body = false`` leaves it out)

Timelines: "tick" (sequence = tick index) and "time" (duration since the session's first
tick on the monotonic clock); the teacher samples use "teacher_time" (receipt time, same
origin). "No correction" (an absent row) and "correction = 0" (a row of zeros) stay apart.

Cost: a Python ``rr.log`` call costs ~30 us and a ``send_columns`` 0.3-1 ms whatever its row
count, so rows are buffered per entity and each entity is sent as one column chunk every
``[log] batch_ticks`` ticks, the entities' turns spread round-robin over the ticks. The tick
only appends its rows; building and sending the chunks is done by a thread of its own
(robot_side.log_columns.ChunkSender, in hand-over order, while the tick thread sleeps).
Every tick still has its own row on the "tick" timeline; a live viewer sees the data
``batch_ticks`` periods late. ``close()`` sends what is left.

A recording is only created when it has a sink (a file, a spawned or a connected viewer, a
served web viewer: robot_side.viewer): a sink-less ``RecordingStream`` buffers in RAM without
bound.

Crash safety: besides the column batching above, the stream is flushed to the file every
``[log] file_flush_s`` (a non-blocking ``flush``), so a SIGKILLed daemon's .rrd holds every
tick up to about ``batch_ticks`` periods + ``file_flush_s`` before the kill (the file then has
no footer, and its last message may be cut short: a reader keeps the whole messages before
it). The disk's free space is checked at start and every few seconds
(``robot_side.disk_space``): below ``min_free_disk_mb`` the recording stops cleanly
(:attr:`TickLogger.stopped_reason`) and the robot loop goes on.
"""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.body_log import BodyLog
from robot_side.config import LogConfig
from robot_side.disk_space import DiskSpaceCheck
from robot_side.intake import TeacherBatch
from robot_side.log_columns import ChunkSender, Rows
from robot_side.nao_body import BODY_JOINT_NAMES
from robot_side.viewer import ViewerOptions, live_sinks
from robot_side.vocabulary import MODEL_SENSOR_NAMES, signal_names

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
_ANGLE_INDEX = [MODEL_SENSOR_NAMES.index("AngleX"), MODEL_SENSOR_NAMES.index("AngleY")]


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
    # For the 3D body (robot_side.body_log): the torso's world pose where the endpoint knows it
    # (simulation ground truth; None: from the torso angles) and the FSRs (support foot).
    base_position_m: np.ndarray | None = None
    base_rpy_rad: np.ndarray | None = None
    fsr_kg: np.ndarray | None = None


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
        # The correction series are named by the space's signals (robot_side.vocabulary).
        self.channel_names = signal_names(correction_space)
        self.enabled = bool(record_path is not None or viewer.any)
        self._t0_ns: int | None = None
        self.frames = 0
        self.teacher_samples = 0
        self._rec = None
        self._batch_ticks = config.batch_ticks
        self._columns: dict[str, Rows] = {}
        self._turns: dict[str, int] = {}
        self._teacher: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._sender: ChunkSender | None = None
        self._teacher_turn = 0
        self._body: BodyLog | None = None
        self.stopped_reason: str | None = None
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
        import rerun as rr

        from robot_side.blueprint import default_blueprint

        self._rr = rr
        self._rec = rr.RecordingStream(
            config.application_id,
            batcher_config=rr.ChunkBatcherConfig(
                flush_tick=config.flush_tick_s, flush_num_bytes=config.flush_num_bytes
            ),
        )
        blueprint = default_blueprint()
        sinks = []
        if self.record_path is not None:
            self.record_path.parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(self.record_path), write_footer=config.write_footer))
        sinks.extend(live_sinks(rr, self._rec, viewer))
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
        if config.body:
            self._body = BodyLog(rr, self._rec, correction_space=correction_space)
            # The body's sends take the last turns (the ~20 entities take 1, 2, ...).
            n = len(self._body.sends)
            self._body_turns = {(self._batch_ticks - n + i) % self._batch_ticks: (rows, send)
                                for i, (rows, send) in enumerate(self._body.sends)}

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

    def _column(self, path: str) -> Rows:
        rows = self._columns.get(path)
        if rows is None:
            rows = self._columns[path] = Rows()
            # Turn 0 is the teacher stream's; the entities take the next turns in order.
            self._turns[path] = len(self._columns) % self._batch_ticks
        return rows

    def log_frame(self, frame: TickFrame) -> None:
        if self._rec is None:
            return
        if self._t0_ns is None:
            self._t0_ns = frame.t_mono_ns
            self._rec.log("robot/session", self._rr.AnyValues(start_mono_ns=frame.t_mono_ns), static=True)
        k = frame.tick
        t = frame.t_mono_ns - self._t0_ns
        add = self._add
        add("robot/timing", k, t, (frame.period_ms, frame.period_error_ms, frame.tick_work_ms, frame.logging_ms))
        add("robot/walk/phase", k, t, (float(frame.walk_phase),))
        add("robot/sensors/raw", k, t, frame.sensors_raw)
        add("robot/sensors/smoothed", k, t, frame.sensors_smoothed)
        for name, i in zip(BAND_SENSORS, _BAND_INDEX):
            mu, sd = frame.sensor_mean[i], frame.sensor_std[i]
            add(f"robot/sensors/band/{name}", k, t, (frame.sensors_smoothed[i], mu, mu - sd, mu + sd))
        add("robot/action/model", k, t, frame.model_action)
        add("robot/action/command", k, t, frame.command)
        add("robot/joints/measured", k, t, frame.measured_joints)
        if frame.received_values is not None:
            add("robot/correction/received", k, t, frame.received_values)
        if frame.scaled_values is not None:
            add("robot/correction/scaled", k, t, frame.scaled_values)
        add("robot/correction/applied", k, t, frame.applied_correction)
        add("robot/correction/joint_deltas", k, t, frame.joint_deltas)
        add("robot/flags", k, t, (float(frame.received), float(frame.fresh), float(frame.deadman),
                                   float(frame.intervening), float(frame.applied), float(frame.fallen),
                                   float(frame.policy_applied)))
        add("robot/intake/counters", k, t, tuple(float(c) for c in frame.counters))
        add("robot/lease", k, t, (-1.0 if frame.lease_holder is None else float(frame.lease_holder),))
        add("robot/stop", k, t, (float(frame.stopped), float(frame.stop_holding),
                                 -1.0 if frame.stopped_by is None else float(frame.stopped_by)))
        if frame.sample_age_ms is not None:
            add("robot/intake/sample_age_ms", k, t, (frame.sample_age_ms,))
        if self._body is not None:
            self._body.add(tick=k, t_ns=t, measured_joints=frame.measured_joints,
                           base_position_m=frame.base_position_m, base_rpy_rad=frame.base_rpy_rad,
                           torso_angle_rad=frame.sensors_raw[_ANGLE_INDEX], fsr_kg=frame.fsr_kg,
                           applied_correction=frame.applied_correction)
        self.frames += 1
        self._tick_done(k)

    def _add(self, path: str, tick: int, t_ns: int, row: Any) -> None:
        (self._columns.get(path) or self._column(path)).add(tick, t_ns, row)

    def _tick_done(self, tick: int) -> None:
        turn = tick % self._batch_ticks
        for path, rows in self._columns.items():
            if self._turns[path] == turn:
                self._hand_over(functools.partial(self._send, path), rows)
        if turn == self._teacher_turn:
            self._hand_over_teacher()
        if self._body is not None and (body_turn := self._body_turns.get(turn)) is not None:
            self._hand_over(body_turn[1], body_turn[0])
        if self.record_path is None:
            return
        now = time.monotonic()
        if now >= self._next_flush_s:
            self._next_flush_s = now + self.config.file_flush_s
            # After the chunks handed over before it; started, not waited for (crash safety, see above).
            self._sender.submit(functools.partial(self._rec.flush, timeout_sec=0.0))
        if self._disk is not None and (reason := self._disk.check(now)) is not None:
            self.stop_recording(reason)

    def _hand_over(self, send: Any, rows: Rows) -> None:
        """The rows buffered so far go to the sender (its thread builds and sends the chunk)."""
        if rows:
            self._sender.submit(functools.partial(send, rows.take()))

    def _hand_over_teacher(self) -> None:
        if self._teacher:
            self._sender.submit(functools.partial(self._send_teacher, self._teacher))
            self._teacher = []

    def sender_stats(self) -> dict[str, Any]:
        """The sender thread's counts and the durations of its last sends (ms), for the summary and benches."""
        s = self._sender
        if s is None:
            return {"sent": 0, "failures": 0, "max_backlog": 0, "send_ms": []}
        return {"sent": s.sent, "failures": s.failures, "max_backlog": s.max_backlog, "send_ms": list(s.send_ms)}

    def stop_recording(self, reason: str) -> None:
        """End the recording now, keeping what it holds (e.g. the disk is nearly full)."""
        log.error("recording stopped at frame %d: %s; the robot loop goes on", self.frames, reason)
        self.stopped_reason = reason
        self.close()

    def _send(self, path: str, rows: Rows) -> None:
        """One entity's rows as one column chunk (on the sender's thread)."""
        rr = self._rr
        self._rec.send_columns(
            path,
            indexes=[rr.TimeColumn("tick", sequence=rows.tick_array()),
                     rr.TimeColumn("time", duration=rows.duration_array())],
            columns=rr.Scalars.columns(scalars=np.asarray(rows.rows, dtype=float)),
        )

    def log_teacher(self, batch: TeacherBatch, tick: int) -> None:
        """The raw samples of one tick: values, deadman, sender_id, admitted, on the receipt-time timeline."""
        n = len(batch)
        if self._rec is None or n == 0 or not self.config.teacher_samples:
            return
        t0 = self._t0_ns if self._t0_ns is not None else int(batch.t_recv_mono_ns[0])
        admitted = batch.admitted if batch.admitted is not None else np.ones(n, dtype=bool)
        samples = np.hstack([batch.values, batch.deadman.astype(float).reshape(n, 1),
                             batch.sender_id.astype(float).reshape(n, 1), admitted.astype(float).reshape(n, 1)])
        self._teacher.append((batch.t_recv_mono_ns - t0, np.full(n, tick, dtype=np.int64), samples))
        self.teacher_samples += n

    def _send_teacher(self, batches: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> None:
        rr = self._rr
        t_ns = np.concatenate([b[0] for b in batches])
        ticks = np.concatenate([b[1] for b in batches])
        samples = np.vstack([b[2] for b in batches])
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
            for path, rows in self._columns.items():
                self._hand_over(functools.partial(self._send, path), rows)
            self._hand_over_teacher()
            if self._body is not None:
                for rows, send in self._body.sends:
                    self._hand_over(send, rows)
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
        log.debug("rerun recording closed in %.1f ms", (time.perf_counter() - t0) * 1e3)
