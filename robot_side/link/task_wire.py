"""The task domains' side of the wire: the free-space model, the resolutions and the decision schema.

Everything here is what a task robot and the teacher console both speak; it imports nothing
but :mod:`robot_side.link.wire` and :mod:`robot_side.link.field_geometry` (the field frame,
the slots' bearings, poses), so the console (teleop) depends on the task domains through
these modules only (tests/test_layering.py).

**The resolutions** of MRM+C obstacle avoidance (thesis 6.1.1-6.1.3): low (5 slots),
medium (9), high (the 15 finest); ``robot_side.tasks.obstacle.resolutions`` holds what
they compute.

**The decision broadcast** (thesis 5.6.1, 6.1.4):

At every decision (and as often as it likes while executing one) a task robot broadcasts a
:class:`~robot_side.link.wire.RobotState` on ``Keys(...).state``; the console answers with a
:class:`~robot_side.link.wire.TeacherCommand` on ``Keys(...).command``. This module is the one
place that says what the numbers mean; both sides import it.

RobotState fields used (layout version 1)::

    tick         decision_seq (u32): which decision this is; a command names it back
    walk_phase   skill: the dribble task's ball-handling state (SKILL_*), 0 for obstacle
    resolution   0 low, 1 medium, 2 high (obstacle); 0 for dribble (one resolution)
    action_code  obstacle: the chosen slot index at ``resolution`` (low 0..4, medium 0..8,
                 high 0..14) or ACTION_POINT for a destination point;
                 dribble: ACTION_SHOOT (0) / ACTION_DRIBBLE (1), the codes of
                 robot_side.tasks.dribble.model; ACTION_NONE when nothing is decided yet
    intervening  the action executed is the teacher's (a command replaced the model's)

    sensors[i]   (<= 56 floats)
      0   layout version (1)
      1   task: 1 obstacle, 2 dribble
      2   episode number (the console's path trail restarts when it changes)
      3-5 believed pose x_m, y_m, theta_rad (the field frame above)
      6   believed goal distance_m
      7-21   15 free-space slot distances_m (slot 0 rightmost)
      22-36  15 goal flags (0/1)
      37  ball seen (0/1), 38 ball distance_m, 39 ball bearing_rad (robot frame)
      40  n_level: length of the level state that follows (<= 16)
      41..   the state at ``resolution`` as the robot computed it, for display: low/medium
             the obstacle f_state [occupied 0/1 per slot, goal_slot]; high and dribble
             send none (0 values): the finest state is sensors 6-36 already

    action[i]    (7 floats)
      0 destination valid (0/1), 1 destination x_m, 2 destination y_m (field frame)
      3 direction valid (0/1), 4 direction bearing_rad (robot frame; the chosen slot's
        centre, or the dribble direction)
      5 source: 0 model, 1 correction (a stored demonstration), 2 teacher (this decision)
      6 similarity of the reused demonstration, or -1

Teacher commands (:func:`elaborate_command`, :func:`correct_direction_command`,
:func:`correct_point_command`, :func:`correct_kick_command`)::

    ELABORATE  resolution = the robot's current resolution, action_code 0, params ()
    CORRECT    obstacle low/medium: action_code = slot index at that resolution
                 (radio button b -> medium slot b; at low only even buttons: low slot b // 2),
                 params (bearing_rad of that slot's centre,)
               obstacle high: action_code ACTION_POINT, params (x_m, y_m) in the field frame
               dribble: action_code ACTION_SHOOT or ACTION_DRIBBLE, resolution 0; params
                 () leaves the dribble direction to the model, (dir_slot, bearing_rad)
                 gives it (dir_slot 0..14, the 15 direction buttons of the dribble console)
    decision_seq = the RobotState.tick the teacher was looking at
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from robot_side.link import wire
from robot_side.link.field_geometry import N_SLOTS, SLOT_CENTRES_RAD, Pose2D

# -- the free-space model and perception -----------------------------------------------
# The visual sonar sees no farther than this; a free slot reads this distance.
MAX_FREE_DISTANCE_M = 3.0

# The robot as in thesis 7.1: a holonomic base no faster than this.
MAX_SPEED_MPS = 0.10


@dataclass(frozen=True)
class FreeSpace:
    """The perceived free-space model (thesis 5.3): per slot the distance to the nearest
    obstacle or ``MAX_FREE_DISTANCE_M``, and whether the slot points at the opponent goal.

    Attributes:
        distances_m: (15,) per-slot free distance, slot 0 rightmost.
        goal_flags: (15,) bool, the slot faces the opponent goal (from the believed pose).
        goal_distance_m: believed distance from the robot to the opponent goal centre.
    """

    distances_m: np.ndarray
    goal_flags: np.ndarray
    goal_distance_m: float

    def state_vector(self) -> np.ndarray:
        """The thesis's S = <dist_1..dist_15, goal_1..goal_15> (distances in cm as there)."""
        return np.concatenate([self.distances_m * 100.0, self.goal_flags.astype(float)])


@dataclass(frozen=True)
class Perception:
    """What the robot believes at a decision point (never ground truth).

    Attributes:
        free_space: the condensed free-space model.
        believed_pose: self-localisation (ground truth plus noise).
        ball_relative: (distance_m, bearing_rad) of the ball from the believed pose, or None.
    """

    free_space: FreeSpace
    believed_pose: Pose2D
    ball_relative: tuple[float, float] | None


# -- the resolutions (thesis 6.1.1-6.1.3) ---------------------------------------------------
LOW, MEDIUM, HIGH = 0, 1, 2
RESOLUTION_NAMES: tuple[str, ...] = ("low", "medium", "high")
RESOLUTION_SLOTS: tuple[int, ...] = (5, 9, N_SLOTS)


# -- the decision broadcast -------------------------------------------------------------------
LAYOUT_VERSION = 1

TASK_OBSTACLE = "obstacle"
TASK_DRIBBLE = "dribble"
TASK_CODES: dict[str, int] = {TASK_OBSTACLE: 1, TASK_DRIBBLE: 2}
TASKS = tuple(TASK_CODES)


# The dribble codes (robot_side.tasks.dribble.model's SHOOT / DRIBBLE are these).
ACTION_SHOOT = 0
ACTION_DRIBBLE = 1
ACTION_NONE = 0xFFFE
# Obstacle, high resolution: the action is a destination point, not a slot.
ACTION_POINT = 0xFFFF

SOURCE_MODEL, SOURCE_CORRECTION, SOURCE_TEACHER = 0, 1, 2
SOURCES: tuple[str, ...] = ("model", "correction", "teacher")

SKILL_NONE = 0
# The ball-handling skills of thesis fig. 5.3, for display only.
SKILLS: tuple[str, ...] = ("none", "search", "approach", "align", "kick")

# The nine radio buttons of fig. 6.7 stand for the medium slots; at low every other one is
# enabled (thesis 6.1.4), at high none. The dribble console has one per direction slot.
N_RADIO = 9
N_RADIO_DRIBBLE = N_SLOTS
LOW_RADIO_BUTTONS: tuple[int, ...] = (0, 2, 4, 6, 8)
MAX_LEVEL_STATE = 16

_I_VERSION, _I_TASK, _I_EPISODE = 0, 1, 2
_I_POSE = 3
_I_GOAL_DIST = 6
_I_DIST = 7
_I_FLAGS = _I_DIST + N_SLOTS
_I_BALL = _I_FLAGS + N_SLOTS
_I_NLEVEL = _I_BALL + 3
_I_LEVEL = _I_NLEVEL + 1
N_ACTION_VALUES = 7


class StateLayoutError(ValueError):
    """A RobotState that is not a decision broadcast of a known layout."""


def slot_centres_rad(resolution: int) -> np.ndarray:
    """Centre bearings (robot frame, slot 0 rightmost) of the slots at ``resolution``."""
    n = RESOLUTION_SLOTS[resolution]
    width = math.pi / n
    return np.array([-math.pi / 2 + width * (i + 0.5) for i in range(n)])


def slot_width_rad(resolution: int) -> float:
    return math.pi / RESOLUTION_SLOTS[resolution]


def radio_count(task: str) -> int:
    return N_RADIO_DRIBBLE if task == TASK_DRIBBLE else N_RADIO


def radio_buttons_enabled(task: str, resolution: int) -> tuple[int, ...]:
    """Which radio buttons accept a click (thesis 6.1.4; dribble: all 15 directions)."""
    if task == TASK_DRIBBLE:
        return tuple(range(N_RADIO_DRIBBLE))
    if resolution == LOW:
        return LOW_RADIO_BUTTONS
    if resolution == MEDIUM:
        return tuple(range(N_RADIO))
    return ()


def radio_button_bearing_rad(button: int, task: str = TASK_OBSTACLE) -> float:
    """Where a radio button points (button 0 rightmost): obstacle the medium slot centres,
    dribble the 15 direction slots."""
    return float(slot_centres_rad(HIGH if task == TASK_DRIBBLE else MEDIUM)[button])


def radio_to_slot(resolution: int, button: int) -> int:
    """The slot index at ``resolution`` a radio button stands for (ValueError if disabled)."""
    if resolution == MEDIUM:
        return button
    if resolution == LOW and button in LOW_RADIO_BUTTONS:
        return button // 2
    raise ValueError(f"radio button {button} is disabled at {RESOLUTION_NAMES[resolution]}")


def slot_to_radio(resolution: int, slot: int) -> int | None:
    """The radio button showing ``slot`` at ``resolution`` (None at high)."""
    if resolution == MEDIUM:
        return slot
    if resolution == LOW:
        return LOW_RADIO_BUTTONS[slot]
    return None


def occupancy_from_free_space(free_space: FreeSpace, resolution: int, *, threshold_m: float = 1.2,
                              goal_factor: float = 0.7) -> np.ndarray:
    """Thesis 6.1.1's boolean state (True = occupied) for display when no level state is sent.

    A coarse slot is occupied when the mean distance of the finest slots whose centres fall
    inside it is below 1.2 m, or below min(1.2, 0.7 x goal distance) if one of them faces
    the goal. The task robot's own f_state is authoritative; this is the console's fallback.
    """
    n = RESOLUTION_SLOTS[resolution]
    width = math.pi / n
    d = np.asarray(free_space.distances_m, dtype=float)
    g = np.asarray(free_space.goal_flags, dtype=bool)
    which = np.clip(((SLOT_CENTRES_RAD + math.pi / 2) // width).astype(int), 0, n - 1)
    out = np.zeros(n, dtype=bool)
    for k in range(n):
        members = which == k
        if not members.any():
            continue
        thr = min(threshold_m, goal_factor * free_space.goal_distance_m) if g[members].any() else threshold_m
        out[k] = float(d[members].mean()) < thr
    return out


@dataclass(frozen=True)
class DecisionState:
    """One decision as the robot broadcasts it and the console shows it.

    Attributes:
        task: ``"obstacle"`` or ``"dribble"``.
        decision_seq: the decision's number; a teacher command names it back.
        resolution: 0 low, 1 medium, 2 high (dribble: 0).
        perception: what the robot believes (free space, believed pose, ball).
        level_state: the state at ``resolution`` as the robot computed it (low/medium:
            occupied per slot, high: 15 distances in cm); empty if the task has none.
        action_code: see the module docstring (slot index, ACTION_POINT, SHOOT/DRIBBLE).
        destination_xy_m: where the robot walks to (field frame), or None.
        direction_rad: the chosen direction (robot frame), or None.
        source: ``"model"``, ``"correction"`` or ``"teacher"``.
        similarity: the reused demonstration's similarity, or None.
        skill: the ball-handling skill (index into SKILLS).
        episode: the episode number (the path trail restarts with a new one).
    """

    task: str
    decision_seq: int
    resolution: int
    perception: Perception
    level_state: np.ndarray = field(default_factory=lambda: np.zeros(0))
    action_code: int = ACTION_NONE
    destination_xy_m: tuple[float, float] | None = None
    direction_rad: float | None = None
    source: str = "model"
    similarity: float | None = None
    skill: int = SKILL_NONE
    episode: int = 0

    @property
    def resolution_name(self) -> str:
        return RESOLUTION_NAMES[self.resolution] if self.task == TASK_OBSTACLE else "single"


def encode_decision(d: DecisionState, *, sequence: int, t_send_mono_ns: int | None = None) -> wire.RobotState:
    """Pack a decision into a RobotState (layout version 1, see the module docstring)."""
    if d.task not in TASK_CODES:
        raise StateLayoutError(f"task {d.task!r}; allowed: {list(TASKS)}")
    if not 0 <= d.resolution < len(RESOLUTION_SLOTS):
        raise StateLayoutError(f"resolution {d.resolution}; allowed 0..{len(RESOLUTION_SLOTS) - 1}")
    fs, pose = d.perception.free_space, d.perception.believed_pose
    level = np.asarray(d.level_state, dtype=float).ravel()
    if level.size > MAX_LEVEL_STATE:
        raise StateLayoutError(f"level state of {level.size} values > {MAX_LEVEL_STATE}")
    ball = d.perception.ball_relative
    sensors = [
        float(LAYOUT_VERSION), float(TASK_CODES[d.task]), float(d.episode),
        pose.x_m, pose.y_m, pose.theta_rad, float(fs.goal_distance_m),
        *np.asarray(fs.distances_m, dtype=float).tolist(),
        *np.asarray(fs.goal_flags, dtype=float).tolist(),
        0.0 if ball is None else 1.0, 0.0 if ball is None else ball[0], 0.0 if ball is None else ball[1],
        float(level.size), *level.tolist(),
    ]
    dest, direction = d.destination_xy_m, d.direction_rad
    action = [
        0.0 if dest is None else 1.0, 0.0 if dest is None else dest[0], 0.0 if dest is None else dest[1],
        0.0 if direction is None else 1.0, 0.0 if direction is None else direction,
        float(SOURCES.index(d.source)), -1.0 if d.similarity is None else float(d.similarity),
    ]
    return wire.RobotState(
        sequence=sequence, t_send_mono_ns=time.monotonic_ns() if t_send_mono_ns is None else t_send_mono_ns,
        tick=d.decision_seq, walk_phase=d.skill, resolution=d.resolution, action_code=d.action_code,
        intervening=d.source == "teacher", fallen=False, sensors=tuple(sensors), action=tuple(action),
    )


def decode_decision(state: wire.RobotState) -> DecisionState:
    """Unpack a RobotState of layout version 1 (StateLayoutError if it is not one)."""
    s, a = state.sensors, state.action
    if len(s) < _I_LEVEL or int(s[_I_VERSION]) != LAYOUT_VERSION:
        raise StateLayoutError(f"not a decision broadcast of layout {LAYOUT_VERSION} ({len(s)} sensor values)")
    codes = {v: k for k, v in TASK_CODES.items()}
    task = codes.get(int(s[_I_TASK]))
    if task is None:
        raise StateLayoutError(f"unknown task code {s[_I_TASK]}")
    n_level = int(s[_I_NLEVEL])
    if n_level > MAX_LEVEL_STATE or len(s) != _I_LEVEL + n_level:
        raise StateLayoutError(f"level state of {n_level} values does not match {len(s)} sensor values")
    if len(a) != N_ACTION_VALUES or not 0 <= int(a[5]) < len(SOURCES):
        raise StateLayoutError(f"action of {len(a)} values is not layout {LAYOUT_VERSION}")
    if not 0 <= state.resolution < len(RESOLUTION_SLOTS):
        raise StateLayoutError(f"resolution {state.resolution}")
    free_space = FreeSpace(
        distances_m=np.array(s[_I_DIST:_I_FLAGS], dtype=float),
        goal_flags=np.array(s[_I_FLAGS:_I_BALL], dtype=float) > 0.5,
        goal_distance_m=float(s[_I_GOAL_DIST]),
    )
    pose = Pose2D(float(s[_I_POSE]), float(s[_I_POSE + 1]), float(s[_I_POSE + 2]))
    ball = (float(s[_I_BALL + 1]), float(s[_I_BALL + 2])) if s[_I_BALL] > 0.5 else None
    return DecisionState(
        task=task, decision_seq=state.tick, resolution=state.resolution,
        perception=Perception(free_space=free_space, believed_pose=pose, ball_relative=ball),
        level_state=np.array(s[_I_LEVEL:], dtype=float), action_code=state.action_code,
        destination_xy_m=(float(a[1]), float(a[2])) if a[0] > 0.5 else None,
        direction_rad=float(a[4]) if a[3] > 0.5 else None,
        source=SOURCES[int(a[5])], similarity=None if a[6] < 0 else float(a[6]),
        skill=state.walk_phase, episode=int(s[_I_EPISODE]),
    )


def occupancy(d: DecisionState) -> np.ndarray | None:
    """Occupied per slot at the decision's resolution (low/medium), or None (high, dribble)."""
    if d.task != TASK_OBSTACLE or d.resolution == HIGH:
        return None
    n = RESOLUTION_SLOTS[d.resolution]
    if d.level_state.size in (n, n + 1):  # [occupied..., goal_slot] of the obstacle f_state
        return d.level_state[:n] > 0.5
    return occupancy_from_free_space(d.perception.free_space, d.resolution)


# -- what a teacher says, in process --------------------------------------------------------
# A teacher's word on an obstacle action (fig. 3.3 line 6), as the demonstration databases
# store it (robot_side.mc takes these kinds from here).
CORRECT = "correct"
ELABORATE = "elaborate"


@dataclass(frozen=True)
class ObstacleFeedback:
    """The teacher's word on one obstacle action: ``kind`` CORRECT with the substitute
    ``action`` at the current level, or ELABORATE (``action`` None)."""

    kind: str
    action: np.ndarray | None = None


# The dribble teacher corrects at the first level (Shoot / Dribble) or the second (direction).
ACTION_LEVEL = "action"
DIRECTION_LEVEL = "direction"


@dataclass(frozen=True)
class DribbleFeedback:
    """One dribbling correction (thesis 5.6.1).

    Attributes:
        level: ACTION_LEVEL (first level) or DIRECTION_LEVEL (second level).
        action: ACTION_SHOOT or ACTION_DRIBBLE (the action the robot must execute).
        direction: the dribble direction slot; None with a Dribble at the action level means
            "left to the model's direction selection".
        mistake: the teacher erred on purpose (for statistics only; the robot cannot know).
    """

    level: str
    action: int
    direction: int | None = None
    mistake: bool = False


# -- console actions -> teacher commands --------------------------------------------------
def _command(kind: wire.TeacherCommandKind, d: DecisionState, action_code: int, params: tuple[float, ...], *,
             sequence: int, sender_id: int) -> wire.TeacherCommand:
    return wire.TeacherCommand(
        sequence=sequence, t_send_mono_ns=time.monotonic_ns(), sender_id=sender_id, command=kind,
        resolution=d.resolution, action_code=action_code, decision_seq=d.decision_seq,
        params=tuple(float(p) for p in params),
    )


def elaborate_command(d: DecisionState, *, sequence: int, sender_id: int) -> wire.TeacherCommand:
    """The Elaborate button: go to the next finer resolution (given at ``d.resolution``)."""
    return _command(wire.TeacherCommandKind.ELABORATE, d, 0, (), sequence=sequence, sender_id=sender_id)


def correct_direction_command(d: DecisionState, button: int, *, sequence: int, sender_id: int) -> wire.TeacherCommand:
    """A radio button at low/medium: the slot it stands for (ValueError if disabled)."""
    slot = radio_to_slot(d.resolution, button)
    bearing = float(slot_centres_rad(d.resolution)[slot])
    return _command(wire.TeacherCommandKind.CORRECT, d, slot, (bearing,), sequence=sequence, sender_id=sender_id)


def correct_point_command(d: DecisionState, x_m: float, y_m: float, *, sequence: int,
                          sender_id: int) -> wire.TeacherCommand:
    """A click on the field at high: the destination point (field frame)."""
    if d.task != TASK_OBSTACLE or d.resolution != HIGH:
        raise ValueError("a destination point is only a correction at the high resolution")
    return _command(wire.TeacherCommandKind.CORRECT, d, ACTION_POINT, (x_m, y_m), sequence=sequence,
                    sender_id=sender_id)


def correct_kick_command(d: DecisionState, kick: int, direction_slot: int | None = None, *, sequence: int,
                         sender_id: int) -> wire.TeacherCommand:
    """Shoot/Dribble for the dribble task; a dribble direction slot may be left to the model."""
    if kick not in (ACTION_SHOOT, ACTION_DRIBBLE):
        raise ValueError(f"kick {kick}; allowed ACTION_SHOOT={ACTION_SHOOT}, ACTION_DRIBBLE={ACTION_DRIBBLE}")
    if direction_slot is not None and not 0 <= direction_slot < N_SLOTS:
        raise ValueError(f"dribble direction slot {direction_slot} is not in 0..{N_SLOTS - 1}")
    params: tuple[float, ...] = ()
    if kick == ACTION_DRIBBLE and direction_slot is not None:
        params = (float(direction_slot), float(SLOT_CENTRES_RAD[direction_slot]))
    return _command(wire.TeacherCommandKind.CORRECT, d, kick, params, sequence=sequence, sender_id=sender_id)


def dribble_direction_slot(cmd: wire.TeacherCommand) -> int | None:
    """The dribble direction slot a Dribble correction gives, or None (left to the model)."""
    if cmd.action_code != ACTION_DRIBBLE or not cmd.params:
        return None
    return int(round(cmd.params[0]))


def point_params(cmd: wire.TeacherCommand) -> tuple[float, float]:
    """The (x_m, y_m) field point of a high-resolution correction (ValueError if it has none)."""
    if cmd.action_code != ACTION_POINT or len(cmd.params) != 2:
        raise ValueError(f"not a destination-point correction (action_code {cmd.action_code}, "
                         f"{len(cmd.params)} params)")
    return float(cmd.params[0]), float(cmd.params[1])


def describe_command(cmd: wire.TeacherCommand, task: str) -> str:
    """A one-line description for the console's status and the speech announcer."""
    if cmd.command == wire.TeacherCommandKind.ELABORATE:
        return f"elaborate at {RESOLUTION_NAMES[cmd.resolution]}"
    if task == TASK_DRIBBLE:
        kick = {ACTION_SHOOT: "shoot", ACTION_DRIBBLE: "dribble"}.get(cmd.action_code, str(cmd.action_code))
        slot = dribble_direction_slot(cmd)
        return kick + ("" if slot is None else f" towards slot {slot} ({math.degrees(cmd.params[1]):+.0f} deg)")
    if cmd.action_code == ACTION_POINT:
        return f"go to ({cmd.params[0]:+.2f}, {cmd.params[1]:+.2f}) m"
    return f"correct: slot {cmd.action_code} at {RESOLUTION_NAMES[cmd.resolution]}"
