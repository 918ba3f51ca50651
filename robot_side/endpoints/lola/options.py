"""A LoLA endpoint's options, each default and range written once.

The endpoint (``robot_side.endpoints.lola.endpoint``) takes them as keyword arguments (the keys of
``[endpoint.options]``) and checks them here; the bridge process it starts gets the ones it needs
on its command line, with these defaults for a bridge started by hand.
"""

from __future__ import annotations

from dataclasses import dataclass

from robot_side.common.validation import check_fields, ranged


@dataclass(frozen=True)
class LolaOptions:
    """A LoLA endpoint's options (``[endpoint.options]`` with a lola url): default and range once.

    Attributes:
        stiffness: the leg and arm stiffness once entered (LoLA's 0 .. 1).
        stiffness_ramp_s: entering ramps the stiffness from LoLA's to ``stiffness`` over this.
        target_timeout_ms: targets missing this long make the bridge rest the robot (at least
            two 12 ms LoLA frames).
        startup_timeout_ms: the same until the daemon's first target (its set-up after entering).
        rest_speed_radps: the bridge's ramp to the crouch, no joint faster than this.
        rest_stiffness_s: then the stiffness is lowered to zero over this.
        connect_timeout_s: the bridge waits this long for LoLA's socket (entering, 2 s more for the
            first sensor map).
        silence_timeout_ms: LoLA silent this long ends the bridge (an endpoint error).
        stale_frame_ms: ``read_sensors`` refuses a newest frame older than this.
        period_s: the endpoint's control period (``RobotEndpoint.period_s``).
    """

    stiffness: float = ranged(1.0, 0.0, 1.0, "LoLA stiffness")
    stiffness_ramp_s: float = ranged(0.5, 0.0, 10.0, "s")
    target_timeout_ms: float = ranged(100.0, 24.0, 1000.0, "ms")
    startup_timeout_ms: float = ranged(3000.0, 100.0, 30000.0, "ms")
    rest_speed_radps: float = ranged(1.0, 0.1, 5.0, "rad/s")
    rest_stiffness_s: float = ranged(0.5, 0.0, 5.0, "s")
    connect_timeout_s: float = ranged(5.0, 0.1, 60.0, "s")
    silence_timeout_ms: float = ranged(500.0, 24.0, 10000.0, "ms")
    stale_frame_ms: float = ranged(100.0, 24.0, 10000.0, "ms")
    period_s: float = ranged(0.02, 0.001, 0.1, "s")

    def __post_init__(self) -> None:
        check_fields(self, owner="")  # the daemon's config names [endpoint.options] before the key


DEFAULT_OPTIONS = LolaOptions()
