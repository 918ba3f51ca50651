"""Why a daemon run ended early, and the exit code ``mrmc robot`` gives for it.

Every failure ends the same way (DESIGN.md "Trust and failure"): the safe posture first
(``robot_side.safety.safe_posture``), then the endpoint, recording and session are released, then
the summary names the failure (``"failure": {"kind", "detail", "exit_code"}``) and the
process exits with the kind's code:

    0  the run ended as asked (--seconds, SIGINT, SIGTERM)
    2  bad configuration (nothing started)
    3  endpoint_lost   the robot went away (connection lost, simulator gone)
    4  sensor_fault    [safety] max_sensor_faults_in_row faulty sensor frames in a row
    5  tick_error      an exception inside a tick (the summary carries it)
    6  overruns        [safety] max_overruns_in_row ticks in a row more than a period late
    7  stalled         the loop stood still longer than the guard's heartbeat timeout, or than
                       the LoLA bridge's target timeout (the guard or the bridge has rested the
                       robot; the daemon must not resume it), or longer than the staleness
                       timeout and the robot was rested meanwhile by something else (a hand-run
                       guard, NAOqi itself): nothing is commanded after the resume
    8  fallen          the robot fell (once it holds the crouch), or was not upright at start
                       (then nothing is commanded at all)
"""

from __future__ import annotations

from dataclasses import dataclass

EXIT_OK = 0
EXIT_CONFIG = 2
EXIT_CODES: dict[str, int] = {
    "endpoint_lost": 3,
    "sensor_fault": 4,
    "tick_error": 5,
    "overruns": 6,
    "stalled": 7,
    "fallen": 8,
}


class StopDriving(Exception):
    """Raised inside a tick when the robot must not be commanded again, not even to the safe
    posture: it was rested by something else while the loop stood still, or it was not upright
    when the run began. ``kind`` and ``detail`` are the run's :class:`Failure`'s."""

    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(detail)
        self.kind = kind
        self.detail = detail


@dataclass(frozen=True)
class Failure:
    """A run's failure: its kind (a key of :data:`EXIT_CODES`), what happened, and when."""

    kind: str
    detail: str
    tick: int

    def __post_init__(self) -> None:
        if self.kind not in EXIT_CODES:
            raise ValueError(f"unknown failure kind {self.kind!r}; known: {', '.join(EXIT_CODES)}")

    @property
    def exit_code(self) -> int:
        return EXIT_CODES[self.kind]

    def to_json(self) -> dict[str, object]:
        return {"kind": self.kind, "detail": self.detail, "tick": self.tick, "exit_code": self.exit_code}
