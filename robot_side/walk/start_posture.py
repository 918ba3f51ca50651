"""The way to the walk's start posture, from whatever posture the robot is in.

A walk started from a crouch (the posture ``ALMotion.rest()`` leaves) would otherwise reach its
first command joint by joint, each at the joint-speed limit: the knees straighten before the
ankles follow, the torso tips, and the robot falls within the first second. Before the walk's
first tick the daemon therefore moves every joint *in step* (all arrive together, linearly in
time, as ALMotion's own interpolation does) from where it was last commanded to the cycle's
command at its current phase, slowly enough that no leg joint moves faster than
``[safety] start_speed_radps`` and no joint faster than ``[safety] max_joint_speed_radps``.

A robot already within ``[safety] start_tolerance_rad`` of the start posture at every leg
joint starts walking at once (the joint-speed limiter covers such a step in a tick or two).
A robot that is not upright to begin with (torso roll or pitch beyond ``[safety]
fall_angle_rad``, or unknown) is not driven at all: :func:`why_not_upright` says why.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from robot_side.nao_model.body import BODY_JOINT_NAMES

if TYPE_CHECKING:
    from robot_side.config import SafetyConfig
    from robot_side.walk.controller import MCWalkController

log = logging.getLogger(__name__)

# The joints that carry the robot (ALMotion's LLeg and RLeg chains).
LEG_JOINTS = np.array([n[1:4] in ("Hip", "Kne", "Ank") for n in BODY_JOINT_NAMES])


def why_not_upright(torso_angle_rad: np.ndarray, fall_angle_rad: float) -> str | None:
    """None for an upright robot, else why it must not be walked."""
    angles = np.asarray(torso_angle_rad, dtype=float)
    if angles.size == 0 or not np.all(np.isfinite(angles)):
        return "its torso tilt is unknown (the inertial unit gives no finite angle)"
    tilt = float(np.max(np.abs(angles)))
    if tilt > fall_angle_rad:
        return (f"it is not upright (torso tilt {tilt:.2f} rad > [safety] fall_angle_rad {fall_angle_rad:g}): "
                "stand it up, then start again")
    return None


class StartApproach:
    """The interpolated way from ``start_rad`` to ``goal_rad``; :meth:`next` gives each tick's target."""

    def __init__(self, start_rad: np.ndarray, goal_rad: np.ndarray, *, leg_speed_radps: float,
                 max_speed_radps: float, period_s: float) -> None:
        self.start = np.asarray(start_rad, dtype=float).copy()
        self.goal = np.asarray(goal_rad, dtype=float).copy()
        delta = np.abs(self.goal - self.start)
        seconds = max(float(np.max(delta[LEG_JOINTS], initial=0.0)) / leg_speed_radps,
                      float(np.max(delta, initial=0.0)) / max_speed_radps)
        self.ticks = max(1, math.ceil(seconds / period_s - 1e-9))
        self.seconds = self.ticks * period_s
        self.max_leg_delta_rad = float(np.max(delta[LEG_JOINTS], initial=0.0))
        self.done_ticks = 0

    @staticmethod
    def needed(start_rad: np.ndarray, goal_rad: np.ndarray, tolerance_rad: float) -> bool:
        """Whether any leg joint is farther than ``tolerance_rad`` from the start posture."""
        delta = np.abs(np.asarray(goal_rad, dtype=float) - np.asarray(start_rad, dtype=float))
        return bool(np.max(delta[LEG_JOINTS], initial=0.0) > tolerance_rad)

    @property
    def done(self) -> bool:
        return self.done_ticks >= self.ticks

    def next(self) -> np.ndarray:
        """This tick's target (the goal from the last tick on)."""
        self.done_ticks = min(self.ticks, self.done_ticks + 1)
        return self.start + (self.goal - self.start) * (self.done_ticks / self.ticks)

    def to_json(self) -> dict[str, float | int]:
        return {"ticks": self.ticks, "seconds": self.seconds, "max_leg_delta_rad": self.max_leg_delta_rad}


class StartPosture:
    """The daemon's way to the walk's start posture: before the walk's first tick, and again after
    the crouch was held (a fall, an emergency stop); ``ways`` records each way once arrived."""

    def __init__(self, safety: SafetyConfig, *, period_s: float) -> None:
        self._safety = safety
        self._period_s = period_s
        self._approach: StartApproach | None = None
        self._walking = False
        self.ticks = 0  # ticks spent on the way (not counted against a run's --seconds)
        self.ways: list[dict[str, Any]] = []

    def interrupt(self) -> None:
        """The crouch is held: the next walking tick starts from the start posture's way again."""
        self._walking, self._approach = False, None

    def target(self, controller: MCWalkController, previous_command: np.ndarray, tick: int) -> np.ndarray | None:
        """This tick's target on the way to the walk's start posture, or None: walking."""
        if self._walking:
            return None
        sc = self._safety
        if self._approach is None:
            goal = controller.cycle.command(controller.playback.phase)
            if not StartApproach.needed(previous_command, goal, sc.start_tolerance_rad):
                self._walking = True
                return None
            self._approach = StartApproach(previous_command, goal, leg_speed_radps=sc.start_speed_radps,
                                           max_speed_radps=sc.max_joint_speed_radps, period_s=self._period_s)
            log.info("tick %d: to the walk's start posture over %.2f s (leg joints up to %.2f rad away, at most "
                     "%.2f rad/s)", tick, self._approach.seconds, self._approach.max_leg_delta_rad,
                     sc.start_speed_radps)
        target = self._approach.next()
        self.ticks += 1
        if self._approach.done:
            self.ways.append({"tick": tick, **self._approach.to_json()})
            self._approach, self._walking = None, True
        return target
