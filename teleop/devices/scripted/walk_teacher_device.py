"""The scripted walk teacher as a live teleop device (``mrmc teleop --device walk_teacher``).

It subscribes to the ground truth a simulated robot's daemon broadcasts on
``Keys(...).state + "/truth"`` (see ``robot_side.link.truth_wire``), feeds each new message to
:class:`teleop.teachers.walk_teacher.WalkTeacher` as what the person sees, and reports the
teacher's controller tilts as four axes in [-1, 1] (tilt / saturation tilt) with button 0 =
the deadman. The profile (``walk_teacher_joint`` / ``walk_teacher_task``) scales them into
corrections exactly as the in-process runner does (gamma = 0.1 rad, or 2 cm per full tilt).

Without ground truth (no daemon hook, a real robot) it never intervenes: the deadman stays
released, so the robot runs on its model alone.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from robot_side.link.transport import (
    DEFAULT_PORT,
    Keys,
    command_line_config,
    loopback_endpoint,
    open_session,
)
from robot_side.link.truth_wire import TruthWireError, decode_truth, truth_key
from teleop.devices.protocol import DeviceReading
from teleop.teachers.walk_teacher import (
    WalkTeacher,
    WalkTeacherConfig,
    observation_from_truth,
)


class WalkTeacherDevice:
    """A person with a Wiimote, scripted: reacts to the broadcast ground-truth tilt."""

    name = "walk_teacher"

    def __init__(self, config: WalkTeacherConfig | None = None, *, keys: Keys | None = None,
                 connect: Sequence[str] | None = None, listen: Sequence[str] = (), session=None,
                 lowlatency: bool = True, zenoh_config: str | None = None, mode: str = "peer") -> None:
        self.config = config or WalkTeacherConfig()
        self.keys = keys or Keys()
        self._connect = list(connect) if connect is not None else ([] if listen else [loopback_endpoint(DEFAULT_PORT)])
        self._listen = list(listen)
        self._lowlatency = lowlatency
        self._explicit = (list(listen) if listen else None, list(connect) if connect is not None else None)
        self._zenoh_config = zenoh_config
        self._mode = mode
        self._session_given = session
        self._session = None
        self._sub = None
        self._teacher = WalkTeacher(self.config)
        # The teacher's clock starts at its first sight of the robot (the first ground truth):
        # its start delay lets the walk begin however long before the robot this process was up.
        self._t0_ns: int | None = None
        self.truth_received = 0
        self.truth_rejected = 0
        self.deadman_polls = 0

    def __enter__(self) -> WalkTeacherDevice:
        import zenoh

        self._teacher = WalkTeacher(self.config)
        self._t0_ns = None
        if self._session_given is not None:
            self._session = self._session_given
        else:
            # open_session: a one-line error, and one line if it listens beyond loopback.
            self._session = open_session(command_line_config(
                self._zenoh_config, listen=self._explicit[0], connect=self._explicit[1],
                default_listen=self._listen, default_connect=self._connect, lowlatency=self._lowlatency,
                mode=self._mode), what="walk teacher")
        try:
            # Keep a few messages: polled at 1 kHz we normally take each 50 Hz message as it comes.
            self._sub = self._session.declare_subscriber(truth_key(self.keys.state), zenoh.handlers.RingChannel(16))
        except Exception:
            self._close_session()
            raise
        return self

    def _close_session(self) -> None:
        if self._session is not None and self._session_given is None:
            self._session.close()
        self._session = None

    def __exit__(self, *exc: object) -> None:
        try:
            if self._sub is not None:
                self._sub.undeclare()
        finally:
            self._sub = None
            self._close_session()

    def poll(self) -> DeviceReading:
        now = time.monotonic_ns()
        arrived = []
        if self._sub is not None:
            while True:
                sample = self._sub.try_recv()
                if sample is None:
                    break
                try:
                    arrived.append(decode_truth(sample.payload.to_bytes()))
                except TruthWireError:
                    self.truth_rejected += 1
        self.truth_received += len(arrived)
        if self._t0_ns is None:
            if not arrived:  # not seen the robot yet: hands off
                return DeviceReading(now, True, (0.0,) * 4, (False,))
            self._t0_ns = now
        t_s = (now - self._t0_ns) * 1e-9
        # Stamped on arrival: the person sees them now; the reaction delay starts here.
        seen = None
        for msg in arrived:
            if seen is not None:
                self._teacher.step(t_s, seen)
            seen = observation_from_truth(t_s, msg)
        out = self._teacher.step(t_s, seen)
        self.deadman_polls += int(out.deadman)
        sat = self.config.saturation_tilt_rad
        axes = tuple(float(v) / sat for v in out.tilt_rad)
        return DeviceReading(now, True, axes, (bool(out.deadman),))

    def counters(self) -> dict[str, int]:
        return {"truth_received": self.truth_received, "truth_rejected": self.truth_rejected,
                "deadman_polls": self.deadman_polls, "interventions": self._teacher.intervention_count,
                "lapses": self._teacher.lapse_count}
