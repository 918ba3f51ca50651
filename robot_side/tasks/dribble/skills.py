"""The ball-handling skills as the small state machine of thesis fig. 5.3, over a :class:`BallWorld`.

search for the ball -> approach the ball -> (head scan) select action [decision point]
-> (select dribble direction) -> align -> kick -> search again. The robot goes back to
*search* whenever it loses the ball. The two decision states are not here: the caller (the
Model plus Correction of chapter 5) decides between :meth:`BallHandlingFSM.to_decision` and
:meth:`BallHandlingFSM.execute`.

Every bearing is egocentric: relative to the robot's heading at the decision point, where
it faces the ball (so fig. 5.5's slot angles can be passed as they are).

The skills drive any :class:`BallWorld` (the simulated field,
``sim_bridge.field.world.FieldWorld``, has it); they never import a world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from robot_side.link.field_geometry import N_SLOTS, goal_bearing_rad, wrap_angle
from robot_side.link.task_wire import Perception

# The head scan before each look and before a decision (5.4: "pans its head one more time").
SCAN_TIME_S = 2.0

# Where the robot stands for a kick: this far behind the ball's centre.
STAND_OFF_M = 0.20
# Each approach leg walks at most this far before looking at the ball again.
APPROACH_LEG_M = 1.0
SEARCH_TURN_RAD = math.radians(60.0)
# After bumping into an obstacle on the way: this far back and this far sideways.
SIDE_STEP_BACK_M = 0.10
SIDE_STEP_M = 0.35
_ALIGN_TOL_M = 0.04
_ALIGN_TOL_RAD = math.radians(8.0)

SEARCH, APPROACH, SELECT_ACTION, ALIGN, KICK = "search", "approach", "select_action", "align", "kick"


class Moved(Protocol):
    """What the skills read of one motion command."""

    @property
    def collided(self) -> bool: ...


class Kicked(Protocol):
    """What the skills and the behaviour read of one kick."""

    @property
    def touched(self) -> bool: ...

    @property
    def outcome(self) -> str: ...


class BallReferee(Protocol):
    """What the dribbling behaviour reads of the world's truth to score an episode, as a
    referee at the field would: where the ball really is, goal, out, a collision (never the
    obstacles, never for a decision; a teacher sees the field for itself)."""

    @property
    def ball_xy_m(self) -> tuple[float, float]: ...

    @property
    def ball_in_opponent_goal(self) -> bool: ...

    @property
    def ball_in_own_goal(self) -> bool: ...

    @property
    def ball_out(self) -> bool: ...

    @property
    def collided(self) -> bool: ...


class BallWorld(Protocol):
    """What ball handling needs of the world (as ``ObstacleWorld`` is for obstacle avoidance).

    Bearings and displacements are robot-frame; ``kick`` takes ``"shoot"`` or ``"dribble"``.
    """

    @property
    def time_s(self) -> float: ...

    def wait(self, dt_s: float) -> None: ...

    def see_ball(self) -> tuple[float, float] | None: ...

    def sonar(self) -> np.ndarray: ...

    def perceive(self) -> Perception: ...

    def truth(self) -> BallReferee: ...

    def move_relative(self, dx_m: float, dy_m: float, dtheta_rad: float) -> Moved: ...

    def turn(self, dtheta_rad: float) -> Moved: ...

    def kick(self, kind: str) -> Kicked: ...


@dataclass(frozen=True)
class DecisionPoint:
    """The robot stands at the ball, facing it, after the head scan.

    Attributes:
        perception: what it perceives there (state for the Model and the Correction).
        time_s: simulated time spent reaching it (search, approach, scan).
    """

    perception: Perception
    time_s: float


def shoot_bearing_rad(perception: Perception) -> float:
    """The shoot's target (5.5: the centre of the opponent goal) from the believed pose."""
    return goal_bearing_rad(perception.believed_pose)


class BallHandlingFSM:
    """Fig. 5.3 over a :class:`BallWorld`.

    Args:
        world: the field.
        max_search_s: give up a search (return None from ``to_decision``) after this long.
        max_legs: at most this many approach or alignment legs before searching again.
    """

    def __init__(self, world: BallWorld, *, max_search_s: float = 60.0, max_legs: int = 12) -> None:
        self.world = world
        self.max_search_s = max_search_s
        self.max_legs = max_legs
        self.state = SEARCH

    def search(self) -> tuple[float, float] | None:
        """Look (a head scan), then turn in place and look again until the ball is seen."""
        self.state = SEARCH
        t0 = self.world.time_s
        while True:
            self.world.wait(SCAN_TIME_S)
            seen = self.world.see_ball()
            if seen is not None:
                return seen
            if self.world.time_s - t0 >= self.max_search_s:
                return None
            self.world.turn(SEARCH_TURN_RAD)

    def _side_step(self) -> None:
        # Blocked by an obstacle: step back and sideways, towards the freer side of the
        # robot's own sonar (the low-level walk's obstacle reflex), then look again.
        d = self.world.sonar()
        side = 1.0 if d[N_SLOTS // 2 + 1 :].mean() >= d[: N_SLOTS // 2].mean() else -1.0
        self.world.move_relative(-SIDE_STEP_BACK_M, side * SIDE_STEP_M, 0.0)

    def approach(self, seen: tuple[float, float]) -> bool:
        """Walk to STAND_OFF_M behind the ball, facing it; False if the ball got lost."""
        self.state = APPROACH
        for _ in range(self.max_legs):
            d, b = seen
            if abs(d - STAND_OFF_M) < _ALIGN_TOL_M and abs(b) < _ALIGN_TOL_RAD:
                return True
            leg = min(d - STAND_OFF_M, APPROACH_LEG_M)
            if self.world.move_relative(leg * math.cos(b), leg * math.sin(b), b).collided:
                self._side_step()
            seen = self.world.see_ball()
            if seen is None:
                return False
        # Not there after max_legs (e.g. the ball lies against an obstacle): search again.
        return False

    def to_decision(self) -> DecisionPoint | None:
        """Search, approach, scan: run until the robot stands at the ball ready to decide.

        None if the ball was not found within ``max_search_s`` (or is in a goal), or could
        not be reached within ``4 * max_search_s`` (stuck against an obstacle); the caller
        tells these apart with ``world.truth()`` (the referee's facts)."""
        t0 = self.world.time_s
        while True:
            if self.world.time_s - t0 > 4 * self.max_search_s:
                return None
            seen = self.search()
            if seen is None:
                return None
            if self.approach(seen):
                break
        self.world.wait(SCAN_TIME_S)
        self.state = SELECT_ACTION
        return DecisionPoint(perception=self.world.perceive(), time_s=self.world.time_s - t0)

    def align(self, bearing_rad: float) -> bool:
        """Step round the ball to stand behind it facing ``bearing_rad`` (egocentric, from the
        decision heading); False if the ball got lost."""
        self.state = ALIGN
        remaining = wrap_angle(bearing_rad)
        for _ in range(self.max_legs):
            seen = self.world.see_ball()
            if seen is None:
                return False
            d, b = seen
            if abs(remaining) < 1e-9 and abs(d - STAND_OFF_M) < _ALIGN_TOL_M and abs(b) < _ALIGN_TOL_RAD:
                return True
            bx, by = d * math.cos(b), d * math.sin(b)
            # Face the target direction, or the ball itself once the turn is done.
            phi = remaining if abs(remaining) > 1e-9 else b
            tx, ty = bx - STAND_OFF_M * math.cos(phi), by - STAND_OFF_M * math.sin(phi)
            if self.world.move_relative(tx, ty, phi).collided:
                self._side_step()
            remaining = 0.0
        return self.world.see_ball() is not None

    def execute(self, action: str, bearing_rad: float) -> Kicked:
        """Align for ``bearing_rad`` and kick with ``action`` ("shoot" or "dribble"); the FSM
        goes back to search. A lost ball gives an untouched kick."""
        aligned = self.align(bearing_rad)
        self.state = KICK
        # Kick even if alignment lost the ball: an untouched kick is a failure the caller sees.
        del aligned
        result = self.world.kick(action)
        self.state = SEARCH
        return result
