"""The teacher's 1 kHz correction stream over Zenoh (thesis 4.3.1: 1 kHz so that drops still
leave ~50 Hz at the robot).

Every tick: poll the device, hand the newest robot state to devices that react to it, run
the profile's conditioning, publish one CorrectionSample, then wait for the next deadline on
the shared :class:`robot_side.common.pacing.RatePacer`. The loop runs in the calling thread, which
is the thread that owns pygame for the pygame devices.

``main(conf, keys, device=..., profile=...)`` is the typed entry point tests call directly
(zenoh-python's idiom); argument parsing lives in :mod:`teleop.cli`.
"""

from __future__ import annotations

import logging
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Protocol, runtime_checkable

import zenoh

from robot_side.common.pacing import RatePacer
from robot_side.link.transport import Keys, declare_correction_publisher, has_link, open_session
from robot_side.link.wire import (
    AdviceStep,
    CorrectionSample,
    RobotState,
    StopCause,
    StopMessage,
    TeacherCommand,
    TeacherCommandKind,
    WireError,
    decode_state,
    encode_command,
    encode_correction,
    encode_stop,
)
from teleop.conditioning import Conditioned
from teleop.devices.protocol import (
    DeviceReading,
    InputDevice,
    ReportsCounters,
    RobotStateObserver,
)
from teleop.profiles import Profile

log = logging.getLogger(__name__)

# A robot state broadcast older than this means the link to the robot is down (the daemon
# broadcasts every 20 ms tick).
LINK_TIMEOUT_S = 0.25
# No robot state for this long: say so while running (no daemon, a wrong host or port, another
# --robot or --prefix, a transport mismatch), and again in the exit summary.
NO_STATE_WARN_S = 2.0
# What the robot reports for a sender whose samples it applies or could apply.
_STATUS_OK = ("accepted", "holder")
# A run gives up (``PublisherStats.gave_up``) when no robot state came within WAIT_ROBOT_S of
# the session opening, or when the robot refused this teacher's samples (or never heard them
# while its state arrived) for longer than REFUSED_S: streaming on would only look like teaching.
WAIT_ROBOT_S = 5.0
REFUSED_S = 10.0
GIVE_UP_REASONS = ("no_robot_state", "refused", "not_heard")
# Sleep-then-spin margin: at 1 kHz a 0.2 ms spin keeps sub-ms pacing without burning half a
# core (the robot consumes the newest sample every 20 ms; the machines have 2 cores).
DEFAULT_SPIN_S = 0.0002
VIEW_PERIOD_S = 0.1


@dataclass
class PublisherStats:
    """Counters of one publisher run (printed on exit; the JSON of ``mrmc teleop --json``).

    Attributes:
        sent: correction samples published.
        late: ticks that started after their deadline.
        overruns: ticks more than a whole period late.
        device_errors: polls that raised (the tick then sends no deadman).
        disconnected_ticks: ticks with the device gone.
        deadman_ticks: ticks whose sample held the deadman.
        states_received: robot state broadcasts decoded.
        states_rejected: robot state broadcasts that failed to decode.
        sender_id: this stream's sender id.
        session: this run's session number (wire version 3; new at every start, so the robot
            takes a restarted sender's new sequence at once).
        seconds: wall time of the run, session opening included.
        device_counters: the device's own counters, if it reports any.
        advice_sent: advice operators the teacher gave from the view (A-OPI, sent as commands).
        stops_sent: emergency STOPs sent (the profile's stop button).
        held_by_other_ticks: ticks on which the robot's newest state said another teacher
            holds the control lease ("robot held by another teacher").
        robot_status: what the robot last reported doing with this teacher's samples
            (robot_side.link.wire.SENDER_STATUSES), None if it never mentioned this sender.
        robot_rejections: robot states that reported a rejection of this teacher, by reason.
        robot_stopped: the robot reported an emergency stop.
        link_warnings: what went wrong with the link, in words (also logged while running).
        gave_up: why the run ended by itself (one of GIVE_UP_REASONS), None if it did not.
        gave_up_line: the same in one line for the person, naming the cause.
    """

    sent: int = 0
    late: int = 0
    overruns: int = 0
    device_errors: int = 0
    disconnected_ticks: int = 0
    deadman_ticks: int = 0
    states_received: int = 0
    states_rejected: int = 0
    sender_id: int = 0
    session: int = 0
    seconds: float = 0.0
    device_counters: dict[str, int] = field(default_factory=dict)
    advice_sent: int = 0
    stops_sent: int = 0
    held_by_other_ticks: int = 0
    robot_status: str | None = None
    robot_rejections: dict[str, int] = field(default_factory=dict)
    robot_stopped: bool = False
    link_warnings: list[str] = field(default_factory=list)
    gave_up: str | None = None
    gave_up_line: str | None = None

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


@dataclass(frozen=True)
class LinkState:
    """What the view shows about the robot link."""

    up: bool
    last_state_age_s: float | None
    robot_intervening: bool
    robot_fallen: bool
    # The newest robot state broadcast (phase, smoothed sensors, applied correction), if any.
    state: RobotState | None = None
    # The lease and what the robot says of this teacher's samples (robot_side.link.lease, wire v2).
    held_by_other: bool = False
    holder_id: int | None = None
    robot_status: str | None = None
    robot_stopped: bool = False


def why_nothing_applies(state: RobotState | None) -> str:
    """The robot's own reason, from its state's flags, why nothing a teacher sends applies now
    ('' for none): the views of ``mrmc teleop`` and the teacher console show it."""
    if state is None:
        return ""
    if state.stopped:
        return "EMERGENCY STOPPED"
    if state.waiting_estop:
        return "waiting for E-stop check-in"
    if state.approaching:
        return "moving to the walk's start posture"
    return ""


class RobotLinkWatch:
    """What the robot's state broadcasts say about this teacher: the lease, rejections, STOP,
    and silence; warns once per change while running."""

    def __init__(self, sender_id: int, state_key: str, t_start_ns: int, *, wait_robot_s: float | None = None,
                 refused_s: float | None = None) -> None:
        self.sender_id = sender_id
        self.state_key = state_key
        self.t_start_ns = t_start_ns
        self.wait_robot_ns = None if wait_robot_s is None else int(wait_robot_s * 1e9)
        self.refused_ns = None if refused_s is None else int(refused_s * 1e9)
        self._silent_warned = False
        self._last_status: str | None = None
        self._held_warned = False
        self._estop_warned = False
        # Since when the robot has refused this teacher's samples (or has not mentioned them
        # in any state), without a break; None while it applies or could apply them.
        self._refused_since_ns: int | None = None
        self._unheard_since_ns: int | None = None
        self._state: RobotState | None = None

    def _warn(self, stats: PublisherStats, text: str) -> None:
        log.warning("teleop: %s", text)
        if text not in stats.link_warnings:
            stats.link_warnings.append(text)

    def warn_never(self, stats: PublisherStats) -> None:
        self._warn(stats, f"no robot state was received on {self.state_key} during the whole run: the robot "
                          "daemon never answered (not running, another host/port/--robot, or refused)")

    def on_state(self, state: RobotState, stats: PublisherStats, now_ns: int | None = None) -> None:
        now = time.monotonic_ns() if now_ns is None else now_ns
        self._silent_warned = False
        self._state = state
        if state.waiting_estop and not self._estop_warned:
            self._estop_warned = True
            self._warn(stats, "the robot waits for an E-stop check-in (mrmc estop): nothing applies until one "
                              "checks in")
        if state.stopped and not stats.robot_stopped:
            stats.robot_stopped = True
            by = "" if state.stopped_by is None else f" by sender {state.stopped_by:08x}"
            self._warn(stats, f"the robot is EMERGENCY STOPPED{by}: it applies nothing until restarted")
        mine = next((e.status for e in state.senders if e.sender_id == self.sender_id), None)
        if mine is None:
            if self._unheard_since_ns is None:
                self._unheard_since_ns = now
            return
        self._unheard_since_ns = None
        if mine in _STATUS_OK:
            self._refused_since_ns = None
        elif self._refused_since_ns is None:
            self._refused_since_ns = now
        stats.robot_status = mine
        if mine not in _STATUS_OK:
            stats.robot_rejections[mine] = stats.robot_rejections.get(mine, 0) + 1
            if mine != self._last_status and mine not in ("not_lease_holder", "stopped"):
                self._warn(stats, f"the robot rejects this teacher's samples: {mine}")
        self._last_status = mine

    def on_tick(self, state: RobotState | None, last_state_ns: int | None, now_ns: int,
                stats: PublisherStats) -> bool:
        """Count this tick; True if the robot is held by another teacher."""
        since = self.t_start_ns if last_state_ns is None else last_state_ns
        if not self._silent_warned and now_ns - since > NO_STATE_WARN_S * 1e9:
            self._silent_warned = True
            what = "no robot state" if last_state_ns is None else "the robot state stopped"
            self._warn(stats, f"{what} on {self.state_key} for {NO_STATE_WARN_S:.0f} s: is the robot daemon "
                              "running, on this host and port, with the same --robot, --prefix and transport?")
        held = bool(state is not None and state.holder_id is not None and state.holder_id != self.sender_id
                    and last_state_ns is not None and now_ns - last_state_ns < LINK_TIMEOUT_S * 1e9)
        if held:
            stats.held_by_other_ticks += 1
            if not self._held_warned:
                self._held_warned = True
                log.warning("teleop: robot held by another teacher (sender %08x): this stream is not applied",
                            state.holder_id)
        else:
            self._held_warned = False
        return held

    def give_up(self, last_state_ns: int | None, now_ns: int, *, linked: Callable[[], bool]) -> tuple[str, str] | None:
        """(reason, line) once the run should end by itself (see WAIT_ROBOT_S), else None;
        ``linked()`` says whether the session reached anyone (asked only then)."""
        if last_state_ns is None:
            if self.wait_robot_ns is None or now_ns - self.t_start_ns <= self.wait_robot_ns:
                return None
            wait = f"{self.wait_robot_ns / 1e9:g} s"
            if not linked():
                return "no_robot_state", (f"no robot state within {wait}: not confirmed: no link (no Zenoh peer or "
                                          "router was reached; is the robot daemon running, on this host and port?)")
            return "no_robot_state", (f"no robot state on {self.state_key} within {wait}: a link, but no robot "
                                      "daemon answers (another --robot or --prefix?)")
        if self.refused_ns is None:
            return None
        refused = f"{self.refused_ns / 1e9:g} s"
        if self._refused_since_ns is not None and now_ns - self._refused_since_ns > self.refused_ns:
            status = self._last_status or "?"
            return "refused", (f"the robot has refused this teacher's samples for {refused}: {status} "
                               f"({_why(status, self._state)})")
        if self._unheard_since_ns is not None and now_ns - self._unheard_since_ns > self.refused_ns:
            return "not_heard", (f"the robot has not heard this teacher's samples for {refused} although its state "
                                 "arrives: the link does not let them through (an observer's certificate? an access "
                                 "policy without this name?)")
        return None


def _why(status: str, state: RobotState | None) -> str:
    """A refusal reason (robot_side.link.wire.SENDER_STATUSES) in words."""
    if status == "not_lease_holder":
        holder = "" if state is None or state.holder_id is None else f" (sender {state.holder_id:08x})"
        return f"another teacher holds the robot{holder}"
    if status == "stopped":
        return "the robot is emergency-stopped; restart its daemon"
    if status == "version":
        return "this teacher speaks another wire version than the robot; update one of them"
    if status in ("space", "channels"):
        return "the profile's correction space or channel count is not the robot's [correction] space"
    if status == "late":
        return "the samples arrive later than the robot's staleness timeout"
    return "the message did not decode"


class LiveView(Protocol):
    """Something that shows the teacher what is being sent (terminal line, pygame window)."""

    def update(self, reading: DeviceReading, conditioned: Conditioned, link: LinkState,
               stats: PublisherStats) -> None: ...

    def close(self) -> None: ...


@runtime_checkable
class AdviceSource(Protocol):
    """A view where the teacher can also give advice operators with keys (thesis 4.2.2)."""

    def take_advice(self) -> list[AdviceStep]:
        """The advice steps given since the last call."""
        ...


def main(
    conf: zenoh.Config,
    keys: Keys,
    *,
    device: InputDevice,
    profile: Profile,
    rate_hz: float = 1000.0,
    seconds: float | None = None,
    sender_id: int | None = None,
    stop: threading.Event | None = None,
    view: LiveView | None = None,
    spin_s: float = DEFAULT_SPIN_S,
    wait_robot_s: float | None = WAIT_ROBOT_S,
    refused_s: float | None = REFUSED_S,
) -> PublisherStats:
    """Stream ``device`` through ``profile`` on ``keys.correction`` until ``seconds`` or ``stop``.

    The device is opened here (a DeviceError propagates before any session opens); the
    Zenoh session and the device are released in ``finally``. On the way out one last
    sample with zero values and no deadman is sent, so the robot stops applying at once
    instead of at its staleness timeout.

    The run also ends by itself (``stats.gave_up`` says why) when no robot state arrives within
    ``wait_robot_s`` of the session opening, or when the robot refuses this teacher's samples
    (or never mentions them while its state arrives) for longer than ``refused_s``; None turns
    either off.
    """
    stop = stop or threading.Event()
    stats = PublisherStats(sender_id=secrets.randbits(32) if sender_id is None else sender_id & 0xFFFFFFFF,
                           session=secrets.randbits(32))
    conditioner = profile.conditioner()
    observer = device if isinstance(device, RobotStateObserver) else None
    t_start = time.monotonic()
    try:
        with device:
            session = open_session(conf, what="teleop")
            try:
                # The stream's QoS lives in one place for teleop and the benchmark.
                pub = declare_correction_publisher(session, keys.correction)
                # The newest robot state only, read without blocking (RingChannel(1) + try_recv).
                state_sub = session.declare_subscriber(keys.state, zenoh.handlers.RingChannel(1))
                advice_pub = session.declare_publisher(keys.command) if isinstance(view, AdviceSource) else None
                stop_pub = session.declare_publisher(keys.stop) if profile.stop_button is not None else None
                stop_was_down = False
                watch = RobotLinkWatch(stats.sender_id, keys.state, time.monotonic_ns(), wait_robot_s=wait_robot_s,
                                       refused_s=refused_s)
                pacer = RatePacer(rate_hz, spin_s=spin_s)
                seq = 0
                last_state_ns: int | None = None
                last_state = None
                next_view_ns = 0
                warned_missing = False
                t_end = None if seconds is None else time.monotonic_ns() + int(seconds * 1e9)
                log.info("teleop: %s -> %s at %.0f Hz, profile %s (%s), sender %08x",
                         device.name, keys.correction, rate_hz, profile.name, profile.space.name,
                         stats.sender_id)
                while not stop.is_set():
                    now_ns = time.monotonic_ns()
                    if t_end is not None and now_ns >= t_end:
                        break
                    sample = state_sub.try_recv()
                    if sample is not None:
                        try:
                            last_state = decode_state(sample.payload.to_bytes())
                            last_state_ns = now_ns
                            stats.states_received += 1
                            watch.on_state(last_state, stats, now_ns)
                            if observer is not None:
                                observer.observe_state(last_state, now_ns)
                        except WireError as exc:
                            stats.states_rejected += 1
                            log.debug("rejected robot state: %s", exc)
                    try:
                        reading = device.poll()
                    except Exception as exc:  # a flaky device must not stop the stream
                        stats.device_errors += 1
                        if stats.device_errors == 1 or stats.device_errors % 1000 == 0:
                            log.warning("device poll failed (%d so far): %s", stats.device_errors, exc)
                        reading = DeviceReading(time.monotonic_ns(), False)
                    if not reading.connected:
                        stats.disconnected_ticks += 1
                    elif not warned_missing:
                        warned_missing = True
                        missing = conditioner.missing_sources(reading)
                        if missing:
                            log.warning("profile %s: the %s device lacks %s (read as 0)",
                                        profile.name, device.name, ", ".join(missing))
                    held = watch.on_tick(last_state, last_state_ns, now_ns, stats)
                    gave_up = watch.give_up(last_state_ns, now_ns, linked=lambda: has_link(session))
                    if gave_up is not None:
                        stats.gave_up, stats.gave_up_line = gave_up
                        break
                    if stop_pub is not None:
                        b = profile.stop_button
                        down = bool(reading.connected and b < len(reading.buttons) and reading.buttons[b])
                        if down and not stop_was_down:
                            stop_pub.put(encode_stop(StopMessage(stats.stops_sent, time.monotonic_ns(),
                                                                 stats.sender_id, StopCause.OPERATOR)))
                            stats.stops_sent += 1
                            log.warning("teleop: STOP sent (the profile's stop button, %d)", b)
                        stop_was_down = down
                    cond = conditioner(reading)
                    stats.deadman_ticks += cond.deadman
                    msg = CorrectionSample(seq, time.monotonic_ns(), stats.sender_id, cond.values,
                                           cond.buttons, cond.deadman, profile.space, stats.session)
                    pub.put(encode_correction(msg))
                    stats.sent += 1
                    seq += 1
                    if view is not None and now_ns >= next_view_ns:
                        next_view_ns = now_ns + int(VIEW_PERIOD_S * 1e9)
                        age = None if last_state_ns is None else (now_ns - last_state_ns) * 1e-9
                        link = LinkState(
                            up=age is not None and age < LINK_TIMEOUT_S,
                            last_state_age_s=age,
                            robot_intervening=bool(last_state and last_state.intervening),
                            robot_fallen=bool(last_state and last_state.fallen),
                            held_by_other=held,
                            holder_id=None if last_state is None else last_state.holder_id,
                            robot_status=stats.robot_status,
                            robot_stopped=stats.robot_stopped,
                            state=last_state,
                        )
                        view.update(reading, cond, link, stats)
                        if advice_pub is not None:
                            for step in view.take_advice():
                                code, params = step.command_fields()
                                advice_pub.put(encode_command(TeacherCommand(
                                    stats.advice_sent, time.monotonic_ns(), stats.sender_id,
                                    TeacherCommandKind.ADVICE, 0, code, 0, params, stats.session)))
                                stats.advice_sent += 1
                                log.info("advice sent: %s(%+g)", step.operator, step.argument)
                    pacer.wait_next()
                    stats.late, stats.overruns = pacer.late, pacer.overruns
                if stats.states_received == 0 and stats.gave_up is None:
                    watch.warn_never(stats)
                # Release: the robot stops applying now, not at its staleness timeout.
                zero = (0.0,) * len(profile.signals)
                pub.put(encode_correction(CorrectionSample(
                    seq, time.monotonic_ns(), stats.sender_id, zero, 0, False, profile.space, stats.session)))
            finally:
                stats.seconds = time.monotonic() - t_start
                if isinstance(device, ReportsCounters):
                    stats.device_counters = dict(device.counters())
                session.close()
    finally:
        if view is not None:
            view.close()
    return stats
