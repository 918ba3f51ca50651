"""What a daemon run did: its summary, the per-tick timings and the tick counters behind it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from robot_side.common.stats import TimingRing, percentiles
from robot_side.safety.failure import EXIT_OK, Failure
from robot_side.safety.safe_posture import SafePostureResult

if TYPE_CHECKING:
    from robot_side.safety.emergency_stop import StopCounters, StopState
    from robot_side.walk.controller import ControllerStep


@dataclass
class TickCounters:
    """The ticks a run counts by what happened on them (:class:`DaemonSummary`'s ``*_ticks``)."""

    corrected_ticks: int = 0
    nonzero_corrected_ticks: int = 0
    intervening_ticks: int = 0
    autonomous_ticks: int = 0

    def count(self, step: ControllerStep, *, intervening: bool) -> None:
        """One tick: ``intervening`` the teacher's (deadman held, stream fresh, no stop holding)."""
        if intervening:
            self.intervening_ticks += 1
        if step.applied and step.source == "teacher":
            self.corrected_ticks += 1
            if np.any(step.applied_signals != 0.0):
                self.nonzero_corrected_ticks += 1
        self.autonomous_ticks += int(step.applied and step.source == "policy")


def stop_summary(last: StopState | None, counters: StopCounters, *, heartbeat_ms: float) -> dict[str, Any]:
    """The emergency stop of a run (:attr:`DaemonSummary.stop`): its state at the last tick, and its counters."""
    out: dict[str, Any] = {"stopped": False, "cause": None, "stopped_by": None, "stop_tick": None,
                           "stop_mono_ns": None, "heartbeat_ms": heartbeat_ms}
    if last is not None:
        out.update(stopped=last.stopped, cause=last.cause, stopped_by=last.stopped_by, stop_tick=last.stop_tick,
                   stop_mono_ns=last.stop_mono_ns)
    out.update(counters.as_dict())
    return out


@dataclass(frozen=True)
class TickTimings:
    """Per-tick timing a benchmark reads (ms), for the newest ``[loop] timing_window_ticks``
    ticks (all of a shorter run). ``period_error_ms[k]`` is tick k's start minus
    its nominal start relative to tick k-1 (NaN for tick 0); ``sample_age_ms`` is the
    newest correction sample's age on the robot's clock at the tick (NaN before the first)."""

    period_ms: np.ndarray
    period_error_ms: np.ndarray
    tick_work_ms: np.ndarray
    logging_ms: np.ndarray
    sample_age_ms: np.ndarray  # age of the newest correction sample at the tick (NaN: none yet)


class TimingRecord:
    """The newest ``window_ticks`` ticks' timings (:class:`TickTimings`; memory fixed however long the run)."""

    def __init__(self, window_ticks: int) -> None:
        self._ring = TimingRing(window_ticks, 5)
        self.last_logging_ms = 0.0  # the previous tick's, which a tick's log frame carries

    def append(self, period_ms: float, period_error_ms: float, work_ms: float, logging_ms: float,
               sample_age_ms: float | None) -> None:
        self.last_logging_ms = logging_ms
        age = float("nan") if sample_age_ms is None else sample_age_ms
        self._ring.append((period_ms, period_error_ms, work_ms, logging_ms, age))

    def timings(self) -> TickTimings:
        t = self._ring.values()
        return TickTimings(t[:, 0], t[:, 1], t[:, 2], t[:, 3], t[:, 4])


@dataclass(frozen=True)
class DaemonSummary:
    """What a daemon session did.

    Attributes:
        ticks: control ticks run.
        overruns: ticks more than a whole period late (pacer re-anchored).
        late: ticks whose deadline had passed (any amount).
        corrected_ticks: ticks on which a teacher's correction was applied (intervening, on an [correction] every_n_ticks tick).
        nonzero_corrected_ticks: of those, ticks with a non-zero correction.
        intervening_ticks: ticks with the teacher intervening (deadman held, stream fresh).
        rejected: correction messages rejected (all reasons).
        rejected_by_reason: the same by reason.
        intake: the intake's counters (accepted, gaps, reordered, ...).
        distance_m: distance walked from the endpoint's ground truth, None without one.
        fallen: whether a fall was detected; fell_at_tick: when.
        endpoint_error: why the run stopped early if the endpoint was lost, else None.
        autonomous_ticks: ticks on which the correction policy (``--policy``) changed the command.
        clipped_ticks / speed_limited_ticks: ticks whose command safety clipped to the joint
            limits / slowed to the joint speed limit.
        duration_s: wall time of the tick loop.
        rrd: the recording written, if any.
        endpoint: the endpoint URL.
        timings: per-tick timing record.
        advice: advice operators taken from the teacher while walking (A-OPI), in order, and
            how many advice commands were rejected; each new cycle is saved beside the .rrd.
        advice_refused: advice refusals by reason (robot_side.walk.advice_gate.ADVICE_REFUSALS).
        advice_save_failures: revised cycles that could not be saved (logged; the walk goes on).
        lease: the control lease: grants, refused samples, and every change of holder.
        stop: the emergency stop: whether it latched, its cause, who sent it, the tick and
            the robot's monotonic time, and its message counters.
        failure: why the run ended early (``robot_side.safety.failure``), None for a full run.
        safe_posture: what the failure path did to the robot (None without a failure).
        sensor_faults: faulty sensor frames by ``"<kind>:<field>"``; sensor_faulty_frames: how many.
        recording_stopped: why the recording stopped before the end (low disk), else None.
        recording_sender: the recording's sender thread (robot_side.recording.columns): chunks sent,
            failed sends, the largest backlog, the durations (ms) of its newest sends, and the
            purge setting of Rerun's native allocator in effect (robot_side.recording.allocator).
        start_posture: each way to the walk's start posture (robot_side.walk.start_posture): the
            tick it arrived, its ticks and seconds, its largest leg-joint move; its ticks are
            counted in ``ticks`` but not against ``--seconds``.
    """

    ticks: int
    overruns: int
    late: int
    corrected_ticks: int
    nonzero_corrected_ticks: int
    intervening_ticks: int
    rejected: int
    rejected_by_reason: dict[str, int]
    intake: dict[str, Any]
    distance_m: float | None
    fallen: bool
    fell_at_tick: int | None
    endpoint_error: str | None
    autonomous_ticks: int
    clipped_ticks: int
    speed_limited_ticks: int
    duration_s: float
    rrd: str | None
    endpoint: str
    timings: TickTimings = field(repr=False)
    advice: tuple[dict[str, Any], ...] = ()
    advice_rejected: int = 0
    advice_refused: dict[str, int] = field(default_factory=dict)
    advice_save_failures: int = 0
    lease: dict[str, Any] = field(default_factory=dict)
    stop: dict[str, Any] = field(default_factory=dict)
    failure: Failure | None = None
    safe_posture: SafePostureResult | None = None
    sensor_faults: dict[str, int] = field(default_factory=dict)
    sensor_faulty_frames: int = 0
    recording_stopped: str | None = None
    recording_sender: dict[str, Any] = field(default_factory=dict)
    start_posture: tuple[dict[str, Any], ...] = ()

    @property
    def rejected_text(self) -> str:
        """The rejected samples with their reasons, most first: "168 (late 150, not_lease_holder 18)"."""
        reasons = sorted(self.rejected_by_reason.items(), key=lambda kv: -kv[1])
        why = ", ".join(f"{reason} {count}" for reason, count in reasons if count)
        return f"{self.rejected} ({why})" if why else str(self.rejected)

    @property
    def distance_text(self) -> str:
        """The distance walked, or why there is none (an endpoint without ground truth)."""
        return "unknown (no ground truth on this endpoint)" if self.distance_m is None else f"{self.distance_m:.3f} m"

    @property
    def exit_code(self) -> int:
        """``mrmc robot``'s exit code for this run (``robot_side.safety.failure``)."""
        return EXIT_OK if self.failure is None else self.failure.exit_code

    def to_json(self) -> dict[str, Any]:
        return {
            "ticks": self.ticks, "overruns": self.overruns, "late": self.late,
            "corrected_ticks": self.corrected_ticks, "nonzero_corrected_ticks": self.nonzero_corrected_ticks,
            "intervening_ticks": self.intervening_ticks, "rejected": self.rejected,
            "rejected_by_reason": dict(self.rejected_by_reason), "intake": dict(self.intake),
            "distance_m": self.distance_m, "fallen": self.fallen, "fell_at_tick": self.fell_at_tick,
            "endpoint_error": self.endpoint_error, "autonomous_ticks": self.autonomous_ticks,
            "clipped_ticks": self.clipped_ticks, "speed_limited_ticks": self.speed_limited_ticks,
            "duration_s": self.duration_s, "rrd": self.rrd, "endpoint": self.endpoint,
            "advice": list(self.advice), "advice_rejected": self.advice_rejected,
            "advice_refused": dict(self.advice_refused), "advice_save_failures": self.advice_save_failures,
            "lease": dict(self.lease), "stop": dict(self.stop),
            "failure": None if self.failure is None else self.failure.to_json(),
            "safe_posture": None if self.safe_posture is None else self.safe_posture.to_json(),
            "sensor_faults": dict(self.sensor_faults), "sensor_faulty_frames": self.sensor_faulty_frames,
            "recording_stopped": self.recording_stopped, "exit_code": self.exit_code,
            "start_posture": list(self.start_posture),
            "recording_sender": {**{k: v for k, v in self.recording_sender.items() if k != "send_ms"},
                                 "send_ms": percentiles(np.asarray(self.recording_sender.get("send_ms", []),
                                                                   dtype=float))},
            "period_error_ms": percentiles(np.abs(self.timings.period_error_ms)),
            "tick_work_ms": percentiles(self.timings.tick_work_ms),
            "logging_ms": percentiles(self.timings.logging_ms),
            "sample_age_ms": percentiles(self.timings.sample_age_ms),
        }
