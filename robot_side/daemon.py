"""The robot-side 50 Hz daemon: endpoint + model + correction + intake + safety + logger.

One tick (thesis fig. 4.15, with a teacher in the loop):

    read sensors -> intake (the teacher's correction while intervening; advice; the stop)
    -> the walk controller (``robot_side.walk.controller``): smoothing, the model's action
       wc(t), + the teacher's correction on every n-th tick ([correction] every_n_ticks; joint
       space, eqs. 4.1/4.2, or task space, eqs. 4.3-4.8, per [correction] space); with
       --policy and no teacher, + the correction policy's answer through its gate
       (autonomous M+C); t <- t + 1 mod T
    -> safety (after a fall or during a stop the controller holds the crouch and the phase;
       joint limits, joint speed) -> command the joints
    -> broadcast RobotState -> step the simulator (SteppedEndpoint) -> log the frame
    -> wait for the next deadline

:func:`run_daemon` is the typed entry point for tests and benchmarks; :mod:`robot_side.cli`
wraps it for ``mrmc robot``. The endpoint, the Zenoh session and the recording are released
in ``finally`` whatever happens.

Before the walk's first tick (and again after the E-stop heartbeat's wait) the robot is
brought to the walk's start posture, every joint in step (``robot_side.walk.start_posture``); a
robot that is not upright at the start is not driven at all.

Failures (``robot_side.safety.failure``): a faulty sensor frame is never controlled from
(``robot_side.safety.sensor_faults``); too many in a row, an exception inside a tick, too many
overruns in a row, a loop that stood still longer than the guard's heartbeat timeout, or a
fall (once the crouch is held) end the run: the safe posture first
(``robot_side.safety.safe_posture``), then release, then a summary naming the failure, whose
``exit_code`` ``mrmc robot`` returns. A loop that stood still and finds the robot rested
meanwhile by something else ends at once, commanding nothing more
(``robot_side.safety.resume_check``).
"""

from __future__ import annotations

import collections
import gc
import logging
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.common.pacing import RatePacer
from robot_side.config import DaemonConfig
from robot_side.endpoints.protocol import EndpointError, GroundTruthSource, RobotEndpoint, SensorFrame, SteppedEndpoint
from robot_side.endpoints.table import create_endpoint
from robot_side.link import wire
from robot_side.link.intake import CorrectionIntake, IntakeReading
from robot_side.link.lease import LeaseLog
from robot_side.link.state_broadcast import StateBroadcast
from robot_side.link.transport import Keys, open_session, session_config
from robot_side.link.vocabulary import model_sensor_vector
from robot_side.recording.logger import TickFrame, TickLogger
from robot_side.recording.viewer import ViewerOptions
from robot_side.run_summary import DaemonSummary, TickCounters, TimingRecord, stop_summary
from robot_side.safety.emergency_stop import EmergencyStop, StopState
from robot_side.safety.fail_safe import FailSafe
from robot_side.safety.failure import StopDriving
from robot_side.safety.limits import CommandLimiter, FallDetector
from robot_side.safety.resume_check import ResumeCheck
from robot_side.safety.safe_posture import RestingEndpoint
from robot_side.safety.sensor_faults import SensorFaultMonitor
from robot_side.walk.controller import ControllerStep, controller_from_config
from robot_side.walk.cycle import WalkCycle
from robot_side.walk.live_advice import LiveAdvice
from robot_side.walk.start_posture import StartPosture, why_not_upright

log = logging.getLogger(__name__)


class RobotDaemon:
    """The tick loop's state; enter it (opens endpoint, session, recording), then :meth:`run`."""

    def __init__(self, config: DaemonConfig, *, record_path: str | Path | None = None,
                 viewer: ViewerOptions = ViewerOptions(), endpoint: RobotEndpoint | None = None,
                 session: Any = None, policy_path: str | Path | None = None,
                 listen: list[str] | None = None) -> None:
        self.config = config
        self.record_path = Path(record_path) if record_path is not None else None
        self._viewer = viewer
        self._endpoint_given = endpoint
        self._session_given = session
        self._listen = listen
        self.controller = controller_from_config(config, policy_path=policy_path)
        self.period_s = 1.0 / config.loop.rate_hz
        self.keys = Keys(config.zenoh.prefix, config.zenoh.robot)
        self.intake = CorrectionIntake.from_config(config.intake, space=config.correction.space, period_s=self.period_s)
        self.estop = EmergencyStop(heartbeat_ms=config.safety.estop_heartbeat_ms)
        self.advice = LiveAdvice(config.advice, self.controller, record_path=self.record_path)
        self.lease_log = LeaseLog()
        self.last_stop: StopState | None = None
        self.limiter = CommandLimiter(max_joint_speed_radps=config.safety.max_joint_speed_radps, period_s=self.period_s)
        self.fall = FallDetector(fall_angle_rad=config.safety.fall_angle_rad, debounce_ticks=config.safety.fall_debounce_ticks)
        self.sensor_faults = SensorFaultMonitor(config.safety.max_sensor_faults_in_row)
        self.resume = ResumeCheck(staleness_timeout_ms=config.intake.staleness_timeout_ms)
        self.fail_safe = FailSafe(self.limiter, self.resume, period_s=self.period_s)
        self.start_posture = StartPosture(config.safety, period_s=self.period_s)
        self.pacer = RatePacer(config.loop.rate_hz, spin_s=config.loop.spin_s)
        self.endpoint: Any = None
        self.session: Any = None
        self.logger: TickLogger | None = None
        self.broadcast: StateBroadcast | None = None
        self._entered: list[Any] = []
        self._stepped = False
        self._previous_command: np.ndarray | None = None
        self.tick_index = 0
        self.counters = TickCounters()
        self.timing = TimingRecord(config.loop.timing_window_ticks)
        self.last_reading: IntakeReading | None = None
        # Teacher commands (correct / elaborate) are kept for the task domains; the walk ignores them.
        self.teacher_commands: collections.deque[wire.TeacherCommand] = collections.deque(maxlen=1000)

    @property
    def cycle(self) -> WalkCycle:
        """The walk cycle being played (revised by advice)."""
        return self.controller.cycle

    # -- lifetime -----------------------------------------------------------------------
    def __enter__(self) -> RobotDaemon:
        try:
            if self._session_given is None:
                self.session = open_session(session_config(self.config.zenoh, listen=self._listen), what="")
                self._entered.append(self.session.close)
            else:
                self.session = self._session_given
            self.intake.subscribe(self.session, self.keys)
            self._entered.append(self.intake.close)
            self.estop.subscribe(self.session, self.keys)
            self._entered.append(self.estop.close)
            self.broadcast = StateBroadcast(self.session, self.keys)
            self._entered.append(self.broadcast.close)
            self.logger = TickLogger(
                self.config.log, record_path=self.record_path, viewer=self._viewer,
                correction_space=self.config.correction.space,
            )
            self._entered.append(self.logger.close)
            ep = self._endpoint_given or create_endpoint(self.config.endpoint.url, dict(self.config.endpoint.options))
            self.endpoint = ep.__enter__()
            self._entered.append(lambda: ep.__exit__(None, None, None))
            self._stepped = isinstance(self.endpoint, SteppedEndpoint)
            stop_guard = self.resume.start_guard(self.config, listen=self._listen,
                                                 endpoint_given=self._endpoint_given is not None)
            if stop_guard is not None:
                # Registered after the endpoint, so released before it: leaving rests the robot, and
                # the guard must not take that quiet for a dead daemon.
                self._entered.append(stop_guard)
            if isinstance(self.endpoint, GroundTruthSource):
                self._entered.append(self.broadcast.declare_truth())
            if abs(float(self.endpoint.period_s) - self.period_s) > 1e-6:
                log.warning("endpoint expects %.3f s per tick, the loop runs at %.3f s",
                            self.endpoint.period_s, self.period_s)
        except BaseException:
            self._release()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self._release()
        self.advice.close()

    def _release(self) -> None:
        # Release in reverse order: the endpoint first (motors), the session last.
        errors = []
        while self._entered:
            closer = self._entered.pop()
            try:
                closer()
            except Exception as exc:  # noqa: BLE001 - keep releasing the rest; report once below
                errors.append(exc)
        for exc in errors:
            log.error("while releasing the daemon: %s", exc)

    # -- one tick -----------------------------------------------------------------------
    def tick(self) -> None:
        """read -> intake -> controller -> safety -> endpoint -> log (module docstring)."""
        t_start_ns = time.perf_counter_ns()
        k = self.tick_index
        ep = self.endpoint
        # -- read
        frame = ep.read_sensors()
        raw = model_sensor_vector(frame)
        faults = self.sensor_faults.check(frame, k)
        valid = self.sensor_faults.last_valid
        # Never control from a faulty frame: the controller smooths the last valid one and
        # applies no correction; the fall detector still sees the unknown tilt (a fall).
        control_frame = frame if not faults else valid
        # -- intake
        reading = self.intake.poll()
        self.last_reading = reading
        stop = self.estop.poll(k)
        self.last_stop = stop
        self.lease_log.note(reading.lease_events, k)
        self.teacher_commands.extend(reading.commands)
        self.advice.take(reading, stop, k)
        fallen = self.fall.update(frame.torso_angle_rad, k)
        measured = np.asarray(frame.joint_positions_rad, dtype=float)
        if self._previous_command is None:
            if control_frame is None:
                return self._skip_faulty_first_tick()
            why = why_not_upright(control_frame.torso_angle_rad, self.config.safety.fall_angle_rad)
            if why is not None:
                raise StopDriving("fallen", f"the robot was not driven: {why}")
            self._previous_command = np.asarray(control_frame.joint_positions_rad, dtype=float).copy()
        # -- controller (after a fall, and from the first tick after an emergency stop, safety
        # holds the crouch: nothing applied, the walk's phase kept; the stop is latched;
        # before the walk's first tick, the way to its start posture: nothing applied either)
        approach_target = None
        if fallen or stop.holding:
            step = self.controller.hold(control_frame, self.fail_safe.posture.copy())
            self.start_posture.interrupt()
        elif (approach_target := self.start_posture.target(self.controller, self._previous_command, k)) is not None:
            step = self.controller.hold(control_frame, approach_target)
        else:
            step = self.controller.step(control_frame, reading.correction if reading.intervening else None, k,
                                        frame_valid=not faults)
        # -- safety
        command = self.limiter.limit(step.command, self._previous_command)
        self._previous_command = command
        # -- endpoint
        if stop.stopped and isinstance(ep, RestingEndpoint):
            self.fail_safe.rest_for_stop(ep, self._previous_command)
        else:
            self.resume.before_command(ep, k)
            ep.command_joints(command)
        # Broadcast what was just commanded before stepping and logging, so a teacher (and the
        # staleness promise) sees the applied correction as early as it takes effect.
        approaching = approach_target is not None
        self.broadcast.publish_state(k, step.phase, step.sensors, step.applied_signals,
                                     reading.intervening and not faults and not stop.holding and not approaching,
                                     fallen, reading, stop, approaching=approaching)
        if self._stepped:
            ep.step_tick()
        self.counters.count(step, intervening=reading.intervening and not stop.holding)
        # -- log
        t_log_ns = time.perf_counter_ns()
        work_ms = (t_log_ns - t_start_ns) / 1e6
        first = self.pacer.ticks == 0
        period_ms = float("nan") if first else self.pacer.last_period_s * 1e3
        period_error_ms = float("nan") if first else self.pacer.last_period_error_s * 1e3
        # Ground truth is read once a tick, for teachers in other processes and the 3D view only.
        truth = self.endpoint.ground_truth() if self.broadcast.with_truth else None
        if self.logger is not None and self.logger.enabled:
            self._log_frame(k, step, reading, stop, frame, raw, command, measured, fallen, truth,
                            period_ms=period_ms, period_error_ms=period_error_ms, work_ms=work_ms)
        logging_ms = (time.perf_counter_ns() - t_log_ns) / 1e6
        if truth is not None:
            self.broadcast.publish_truth(k, truth)
        self.timing.append(period_ms, period_error_ms, work_ms, logging_ms, reading.sample_age_ms)
        self.tick_index += 1

    def _log_frame(self, k: int, step: ControllerStep, reading: IntakeReading, stop: StopState, frame: SensorFrame,
                   raw: np.ndarray, command: np.ndarray, measured: np.ndarray, fallen: bool, truth: Any, *,
                   period_ms: float, period_error_ms: float, work_ms: float) -> None:
        c = reading.counters
        phase = step.phase
        cycle = self.controller.cycle
        received = None if reading.values is None else np.asarray(reading.values, dtype=float)
        self.logger.log_frame(TickFrame(
            tick=k, t_mono_ns=reading.t_mono_ns, period_ms=period_ms, period_error_ms=period_error_ms,
            tick_work_ms=work_ms, logging_ms=self.timing.last_logging_ms, walk_phase=phase,
            sensors_raw=raw, sensors_smoothed=step.sensors,
            sensor_mean=cycle.sensor_mean[phase], sensor_std=cycle.sensor_std[phase],
            model_action=step.model_action, command=command, measured_joints=measured,
            # What the teacher sent, and the same as the robot would apply it (gain, bound), while fresh.
            received_values=received,
            scaled_values=None if received is None else self.controller.teacher_values(received),
            applied_correction=step.applied_signals, joint_deltas=step.joint_deltas,
            received=reading.received, fresh=reading.fresh, deadman=reading.deadman,
            intervening=reading.intervening, applied=step.applied, fallen=fallen,
            counters=(c.accepted, c.rejected_total, c.gaps, c.reordered, c.duplicates),
            sample_age_ms=reading.sample_age_ms, policy_applied=step.applied and step.source == "policy",
            lease_holder=reading.lease_holder, stopped=stop.stopped, stop_holding=stop.holding,
            stopped_by=stop.stopped_by,
            base_position_m=None if truth is None else truth.base_position_m,
            base_rpy_rad=None if truth is None else truth.base_rpy_rad, fsr_kg=frame.fsr_kg,
        ))
        self.logger.log_teacher(reading.batch, k)

    def _skip_faulty_first_tick(self) -> None:
        # No valid frame yet: nothing is known about where the robot stands, so nothing is sent.
        log.warning("tick %d: faulty sensor frame before any valid one; no command sent", self.tick_index)
        self.tick_index += 1

    def run(self, *, seconds: float | None = None, stop_event: threading.Event | None = None) -> DaemonSummary:
        """Tick until ``seconds`` of ticks (rate * seconds ticks) ran or ``stop_event`` is set."""
        if self.endpoint is None:
            raise RuntimeError("RobotDaemon.run() needs the daemon entered ('with RobotDaemon(...) as d')")
        max_ticks = None if seconds is None else max(1, int(round(seconds * self.config.loop.rate_hz)))
        if self.fall.fallen:
            log.warning("the robot has fallen; holding the safe posture")
        # Everything built so far lives for the session: keep it out of the collector's full
        # passes, which would otherwise walk it during ticks.
        gc.collect()
        gc.freeze()
        t0 = time.perf_counter()
        self.pacer.reset()
        self.pacer.wait_next()  # anchor the schedule
        fell_reported = False
        overruns_in_row = 0
        # The way to the walk's start posture does not count against --seconds.
        while (max_ticks is None or self.tick_index - self.start_posture.ticks < max_ticks) \
                and not (stop_event and stop_event.is_set()):
            try:
                self.tick()
            except Exception as exc:  # noqa: BLE001 - any error ends the run the safe way, reported once
                self.fail_safe.tick_failed(exc, self.tick_index)
                break
            if self.fall.fallen:
                if not fell_reported:
                    fell_reported = True
                    log.warning("fall detected at tick %d: walking stopped, holding the crouch", self.fall.fell_at_tick)
                if self.fail_safe.fall_ends_run(self.fall.fell_at_tick, self._previous_command, self.tick_index):
                    break
            overruns_before = self.pacer.overruns
            self.pacer.wait_next()
            overruns_in_row = overruns_in_row + 1 if self.pacer.overruns > overruns_before else 0
            if overruns_in_row >= self.config.safety.max_overruns_in_row:
                self.fail_safe.stop("overruns", f"{overruns_in_row} ticks in a row more than a period late",
                                    self.tick_index)
                break
            if self.resume.guard_acted():
                self.fail_safe.stop("stalled", "the guard rested the robot (it missed the heartbeat)",
                                    self.tick_index, left_as_is=True)
                break
            # (A stall longer than the guard's timeout is found before the next command,
            # ResumeCheck.before_command, wherever in the loop the process stood still.)
        if self.fail_safe.failure is not None:
            self.fail_safe.come_down(self.endpoint, self._previous_command)
        return self.summary(duration_s=time.perf_counter() - t0)

    def summary(self, *, duration_s: float = 0.0) -> DaemonSummary:
        self.advice.wait_saved()
        counters = self.intake.counters()
        distance = None
        if self.endpoint is not None and isinstance(self.endpoint, GroundTruthSource):
            try:
                distance = float(self.endpoint.ground_truth().distance_walked_m)
            except EndpointError as exc:
                log.error("no ground truth from the endpoint: %s", exc)
        return DaemonSummary(
            ticks=self.tick_index, overruns=self.pacer.overruns, late=self.pacer.late,
            corrected_ticks=self.counters.corrected_ticks,
            nonzero_corrected_ticks=self.counters.nonzero_corrected_ticks,
            intervening_ticks=self.counters.intervening_ticks, rejected=counters.rejected_total,
            rejected_by_reason=dict(counters.rejected), intake=counters.as_dict(), distance_m=distance,
            fallen=self.fall.fallen, fell_at_tick=self.fall.fell_at_tick, endpoint_error=self.fail_safe.endpoint_error,
            autonomous_ticks=self.counters.autonomous_ticks, clipped_ticks=self.limiter.clipped_ticks,
            speed_limited_ticks=self.limiter.speed_limited_ticks, duration_s=duration_s,
            rrd=str(self.record_path) if self.record_path is not None else None,
            endpoint=self.config.endpoint.url,
            timings=self.timing.timings(),
            advice=tuple(self.advice.taken), advice_rejected=self.advice.rejected,
            advice_refused=dict(self.advice.gate.refused), advice_save_failures=self.advice.save_failures,
            lease=self.lease_log.summary(self.intake.lease),
            stop=stop_summary(self.last_stop, self.estop.counters,
                              heartbeat_ms=self.config.safety.estop_heartbeat_ms),
            failure=self.fail_safe.failure, safe_posture=self.fail_safe.safe_posture_result,
            sensor_faults=dict(self.sensor_faults.counts), sensor_faulty_frames=self.sensor_faults.faulty_frames,
            recording_stopped=None if self.logger is None else self.logger.stopped_reason,
            recording_sender={} if self.logger is None else self.logger.sender_stats(),
            start_posture=tuple(self.start_posture.ways),
        )


def run_daemon(
    config: DaemonConfig,
    *,
    seconds: float | None = None,
    record_path: str | Path | None = None,
    stop_event: threading.Event | None = None,
    viewer: ViewerOptions = ViewerOptions(),
    endpoint: RobotEndpoint | None = None,
    session: Any = None,
    policy_path: str | Path | None = None,
) -> DaemonSummary:
    """Run the daemon in-process until ``seconds`` or ``stop_event``; everything is released on return.

    Args:
        config: the validated daemon config (``robot_side.config.load_config``).
        seconds: run ``round(seconds * rate_hz)`` ticks; None runs until ``stop_event``.
        record_path: write the session's .rrd here (None: no recording unless a viewer).
        stop_event: set it (from another thread or a signal handler) to stop after the tick.
        viewer: live viewers to stream to besides the file (robot_side.recording.viewer.ViewerOptions).
        endpoint: an endpoint object to use instead of ``config.endpoint`` (not yet entered).
        session: an open Zenoh session to use instead of opening one from ``config.zenoh``
            (the caller keeps ownership and closes it).
        policy_path: a correction policy file (``mrmc fit``): run autonomous M+C, the policy
            correcting whenever no teacher intervenes.
    """
    with RobotDaemon(
        config, record_path=record_path, viewer=viewer, endpoint=endpoint,
        session=session, policy_path=policy_path,
    ) as daemon:
        summary = daemon.run(seconds=seconds, stop_event=stop_event)
        # Distance is read while the endpoint is still entered.
        return summary
