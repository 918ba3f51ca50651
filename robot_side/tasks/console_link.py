"""The robot's end of the teacher console: broadcast each decision, take the teacher's commands.

The console (``teleop.console``) and this module speak :mod:`robot_side.link.task_wire`; the
databases are the task domains' own, in the one layout of :mod:`robot_side.tasks.databases`.

A task robot calls :meth:`TaskRobotLink.publish` at every decision (and may again while it
executes one, so the console's path trail follows it), and :meth:`TaskRobotLink.poll` (or
:meth:`~TaskRobotLink.wait_for_command`) to collect the teacher's commands. Each command is
checked against the decision it names and stored as thesis fig. 3.3 says:

- correct at resolution r: the state at r (f_state of the finest state) and the teacher's
  action at r go to r's correction database;
- elaborate at r (< the finest): the finest state goes to the elaboration database,
  stamped with r; at the finest resolution there is nothing finer and it is refused.

What "state at r" and "action at r" are is the task's: :class:`ObstacleRecording` uses
``robot_side.tasks.obstacle.resolutions`` (low/medium: ``[occupied.., goal_slot]`` and the
slot index; high: the finest state and ``(angle_rad, distance_cm)`` relative to the believed
pose, converted from the clicked field point), :class:`DribbleRecording` the dribbling
database of ``robot_side.tasks.dribble.correction`` (S, ``[code, dir_slot or -1]``).
The link only records; switching resolution and executing the corrected action is the task
robot's (it reads the returned :class:`ReceivedCommand`).
"""

from __future__ import annotations

import logging
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from robot_side.link import task_wire as tw
from robot_side.link.field_geometry import N_SLOTS
from robot_side.link import wire
from robot_side.mc import CORRECT, ELABORATE, DemonstrationDatabase
from robot_side.tasks.databases import database_paths
from robot_side.link.transport import Keys

log = logging.getLogger(__name__)

# Rejections beyond the wire's own reasons.
LINK_REJECT_REASONS = ("no_decision", "stale", "resolution", "no_finer", "action", "duplicate", "task")


class TaskRecording(Protocol):
    """How a task turns a decision and a teacher command into database records.

    Attributes:
        n_resolutions: how many correction databases the task has (index = resolution).
    """

    n_resolutions: int

    def level_state(self, decision: tw.DecisionState, resolution: int) -> np.ndarray:
        """The state at ``resolution`` (what a correct command is stored with)."""
        ...

    def finest_state(self, decision: tw.DecisionState) -> np.ndarray:
        """The finest state (what an elaborate command is stored with)."""
        ...

    def action(self, decision: tw.DecisionState, cmd: wire.TeacherCommand) -> np.ndarray:
        """The demonstrated action at the command's resolution (ValueError if invalid)."""
        ...


class ObstacleRecording:
    """MRM+C obstacle avoidance: three resolutions and an elaboration database."""

    n_resolutions = 3

    def __init__(self) -> None:
        from robot_side.tasks.obstacle import resolutions as res

        self._res = res

    def level_state(self, decision: tw.DecisionState, resolution: int) -> np.ndarray:
        return self._res.f_state(resolution)(self.finest_state(decision))

    def finest_state(self, decision: tw.DecisionState) -> np.ndarray:
        return self._res.finest_state(decision.perception)

    def action(self, decision: tw.DecisionState, cmd: wire.TeacherCommand) -> np.ndarray:
        r = cmd.resolution
        if r == tw.HIGH:
            x_m, y_m = tw.point_params(cmd)
            return self._res.relative_action(decision.perception.believed_pose, x_m, y_m)
        if not 0 <= cmd.action_code < tw.RESOLUTION_SLOTS[r]:
            raise ValueError(f"slot {cmd.action_code} is not one of the {tw.RESOLUTION_SLOTS[r]} slots at "
                             f"{tw.RESOLUTION_NAMES[r]}")
        return np.array([float(cmd.action_code)])


class DribbleRecording:
    """M+C ball dribbling: one resolution (the action level of the dribbling database)."""

    n_resolutions = 1

    def __init__(self) -> None:
        from robot_side.tasks.dribble import correction, state

        self._corr, self._state = correction, state

    def level_state(self, decision: tw.DecisionState, resolution: int) -> np.ndarray:
        return self._state.from_perception(decision.perception).vector()

    def finest_state(self, decision: tw.DecisionState) -> np.ndarray:
        return self.level_state(decision, 0)

    def action(self, decision: tw.DecisionState, cmd: wire.TeacherCommand) -> np.ndarray:
        if cmd.action_code not in (tw.ACTION_SHOOT, tw.ACTION_DRIBBLE):
            raise ValueError(f"action code {cmd.action_code} is neither shoot nor dribble")
        slot = tw.dribble_direction_slot(cmd)
        if slot is not None and not 0 <= slot < N_SLOTS:
            raise ValueError(f"dribble direction slot {slot} out of range")
        return np.array([float(cmd.action_code), float(self._corr.LEAVE_TO_MODEL if slot is None else slot)])


RECORDINGS: dict[str, type] = {tw.TASK_OBSTACLE: ObstacleRecording, tw.TASK_DRIBBLE: DribbleRecording}


@dataclass
class TaskDatabases:
    """The databases one teaching session writes: corrections per resolution, elaborations."""

    corrections: tuple[DemonstrationDatabase, ...]
    elaborations: DemonstrationDatabase | None

    def close(self) -> None:
        for db in (*self.corrections, self.elaborations):
            if db is not None:
                db.close()

    def __enter__(self) -> TaskDatabases:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_task_databases(folder: str | Path, task: str) -> TaskDatabases:
    """Open (or create) the session's databases in ``folder``, the files ``ObstacleDatabases``
    and ``DribbleCorrections`` read (one layout: robot_side.tasks.databases); close them with
    ``with`` or ``close()``."""
    if task == tw.TASK_DRIBBLE:
        from robot_side.tasks.dribble.correction import DribbleCorrections

        (path,), _ = database_paths(folder, task)
        Path(folder).mkdir(parents=True, exist_ok=True)
        return TaskDatabases((DribbleCorrections.open(path).db,), None)
    if task != tw.TASK_OBSTACLE:
        raise ValueError(f"task {task!r}; allowed: {list(tw.TASKS)}")
    from robot_side.tasks.obstacle.arbitrator import ObstacleDatabases

    dbs = ObstacleDatabases(folder)
    return TaskDatabases(dbs.corrections, dbs.elaborations)


@dataclass(frozen=True)
class ReceivedCommand:
    """One teacher command and what the link did with it.

    Attributes:
        command: the decoded command.
        accepted: it named the current decision and resolution and was stored.
        reason: why not (one of LINK_REJECT_REASONS), or "" when accepted.
        kind: ``"correct"`` or ``"elaborate"``.
        state: the state it was stored with (level state or finest state), or None.
        action: the demonstrated action at its resolution (correct only), or None.
    """

    command: wire.TeacherCommand
    accepted: bool
    reason: str = ""
    kind: str = ""
    state: np.ndarray | None = None
    action: np.ndarray | None = None


@dataclass
class LinkCounters:
    published: int = 0
    commands_accepted: int = 0
    commands_rejected: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"published": self.published, "commands_accepted": self.commands_accepted,
                "commands_rejected": dict(self.commands_rejected)}


class Announcer:
    """Speaks a line with espeak-ng when it is installed (the thesis's robot used TTS);
    silent otherwise. Never blocks: a line still being spoken makes the next one skipped."""

    def __init__(self, *, enabled: bool = True, program: str = "espeak-ng") -> None:
        self.path = shutil.which(program) if enabled else None
        self._proc: subprocess.Popen | None = None

    @property
    def available(self) -> bool:
        return self.path is not None

    def say(self, text: str) -> bool:
        if self.path is None:
            return False
        if self._proc is not None and self._proc.poll() is None:
            return False
        try:
            self._proc = subprocess.Popen([self.path, text], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        except OSError as exc:
            log.info("speech disabled: %s", exc)
            self.path = None
            return False
        return True

    def close(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            self._proc.terminate()


def describe_decision(d: tw.DecisionState) -> str:
    """What the robot announces: its inferred state and the action it selected."""
    if d.task == tw.TASK_DRIBBLE:
        kick = {tw.ACTION_SHOOT: "shoot", tw.ACTION_DRIBBLE: "dribble"}.get(d.action_code, "searching")
        return f"{kick}"
    occ = tw.occupancy(d)
    if occ is not None:
        free = [str(i) for i, o in enumerate(occ) if not o]
        state = "free slots " + (" ".join(free) if free else "none")
    else:
        state = "high resolution"
    act = "point" if d.action_code == tw.ACTION_POINT else f"slot {d.action_code}"
    return f"{d.resolution_name}. {state}. going to {act}"


class TaskRobotLink:
    """Publishes decisions on ``keys.state`` and stores commands from ``keys.command``.

    Args:
        session: an open Zenoh session (the caller owns it).
        keys: the key expressions.
        task: ``"obstacle"`` or ``"dribble"``.
        databases: where commands are stored (see :func:`open_task_databases`), or None: the
            link only checks commands (the caller's training stores them, e.g. fig. 3.3's
            ``ObstacleMRMC.train_decision`` in ``robot_side.tasks.live``).
        session_id: the teaching session stamped on every record.
        recording: the task's state/action mapping (default: ``RECORDINGS[task]()``).
        speech: announce each new decision by speech when a speech engine is installed.
    """

    def __init__(self, session: Any, keys: Keys, *, task: str, databases: TaskDatabases | None, session_id: str = "",
                 recording: TaskRecording | None = None, speech: bool = False, queue_capacity: int = 64) -> None:
        import zenoh

        if task not in tw.TASKS:
            raise ValueError(f"task {task!r}; allowed: {list(tw.TASKS)}")
        self.task = task
        self.recording = recording or RECORDINGS[task]()
        if databases is not None and len(databases.corrections) != self.recording.n_resolutions:
            raise ValueError(f"{task}: {len(databases.corrections)} correction databases, "
                             f"expected {self.recording.n_resolutions}")
        self.databases = databases
        self.session_id = session_id
        self.counters = LinkCounters()
        self.decision: tw.DecisionState | None = None
        self._seq = 0
        self._seen: set[tuple[int, int]] = set()
        self._announcer = Announcer(enabled=speech)
        self._announced: tuple[int, int] | None = None
        self._pub = session.declare_publisher(keys.state)
        self._sub = session.declare_subscriber(keys.command, zenoh.handlers.RingChannel(queue_capacity))

    def __enter__(self) -> TaskRobotLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._announcer.close()
        for ent in (self._sub, self._pub):
            try:
                ent.undeclare()
            except Exception as exc:  # noqa: BLE001 - a closed session already undeclared it
                log.debug("undeclaring a link entity: %s", exc)

    def publish(self, decision: tw.DecisionState) -> wire.RobotState:
        """Broadcast ``decision``; it becomes the one commands are checked against."""
        if decision.task != self.task:
            raise ValueError(f"a {decision.task} decision on a {self.task} link")
        self._seq += 1
        msg = tw.encode_decision(decision, sequence=self._seq)
        self._pub.put(wire.encode_state(msg))
        self.decision = decision
        self.counters.published += 1
        key = (decision.decision_seq, decision.resolution)
        if self._announced != key:
            self._announced = key
            self._announcer.say(describe_decision(decision))
        return msg

    def _reject(self, cmd: wire.TeacherCommand | None, reason: str, out: list[ReceivedCommand]) -> None:
        self.counters.commands_rejected[reason] = self.counters.commands_rejected.get(reason, 0) + 1
        if cmd is not None:
            out.append(ReceivedCommand(cmd, False, reason))
            log.info("teacher command refused (%s): %s", reason, tw.describe_command(cmd, self.task))

    def _handle(self, cmd: wire.TeacherCommand, out: list[ReceivedCommand]) -> None:
        d = self.decision
        if d is None:
            return self._reject(cmd, "no_decision", out)
        if (cmd.sender_id, cmd.sequence) in self._seen:
            return self._reject(cmd, "duplicate", out)
        self._seen.add((cmd.sender_id, cmd.sequence))
        if cmd.decision_seq != d.decision_seq:
            return self._reject(cmd, "stale", out)
        if cmd.resolution != d.resolution:
            return self._reject(cmd, "resolution", out)
        t_ns = time.monotonic_ns()
        if cmd.command == wire.TeacherCommandKind.ELABORATE:
            if ((self.databases is not None and self.databases.elaborations is None)
                    or cmd.resolution + 1 >= self.recording.n_resolutions):
                return self._reject(cmd, "no_finer", out)
            finest = self.recording.finest_state(d)
            # Fig. 3.3 line 9: the elaborate command with the state in the finest representation.
            if self.databases is not None:
                self.databases.elaborations.append(state=finest, action=None, resolution=cmd.resolution,
                                                   kind=ELABORATE, session=self.session_id, t_ns=t_ns,
                                                   tick=d.decision_seq)
            out.append(ReceivedCommand(cmd, True, "", ELABORATE, finest, None))
        else:
            try:
                action = self.recording.action(d, cmd)
            except ValueError as exc:
                log.info("teacher correction refused: %s", exc)
                return self._reject(cmd, "action", out)
            state = self.recording.level_state(d, cmd.resolution)
            # Fig. 3.3 line 15: the substitute action with the state at its own resolution.
            if self.databases is not None:
                self.databases.corrections[cmd.resolution].append(
                    state=state, action=action, resolution=cmd.resolution, kind=CORRECT, session=self.session_id,
                    t_ns=t_ns, tick=d.decision_seq)
            out.append(ReceivedCommand(cmd, True, "", CORRECT, state, action))
        self.counters.commands_accepted += 1
        log.info("teacher command %s: %s", "stored" if self.databases is not None else "accepted",
                 tw.describe_command(cmd, self.task))

    def poll(self) -> list[ReceivedCommand]:
        """Drain the commands that arrived, check, store; never blocks."""
        out: list[ReceivedCommand] = []
        while (sample := self._sub.try_recv()) is not None:
            try:
                cmd = wire.decode_command(sample.payload.to_bytes())
            except wire.WireError as exc:
                self._reject(None, exc.reason, out)
                continue
            self._handle(cmd, out)
        return out

    def wait_for_command(self, timeout_s: float, *, poll_interval_s: float = 0.005) -> list[ReceivedCommand]:
        """Poll until at least one command arrives or ``timeout_s`` passes (monotonic clock)."""
        deadline = time.monotonic() + timeout_s
        while True:
            got = self.poll()
            if got or time.monotonic() >= deadline:
                return got
            time.sleep(poll_interval_s)


def sample_decision(task: str, *, resolution: int = tw.LOW, decision_seq: int = 1, episode: int = 1,
                    pose: tuple[float, float, float] = (-1.6, 0.35, -0.15)) -> tw.DecisionState:
    """A plausible decision (an obstacle ahead-left, the goal ahead) for demos and tests;
    its action is a simple 'free slot nearest straight ahead', not the task's model."""
    from robot_side.link.field_geometry import (
        GOAL_WIDTH_M,
        OPPONENT_GOAL_X_M,
        SLOT_CENTRES_RAD,
        SLOT_WIDTH_RAD,
        Pose2D,
    )
    from robot_side.link.task_wire import MAX_FREE_DISTANCE_M, FreeSpace, Perception

    p = Pose2D(*pose)
    # An obstacle 0.9 m ahead slightly left; free elsewhere out to the sonar's range.
    dist = np.full(N_SLOTS, MAX_FREE_DISTANCE_M)
    dist[[6, 7, 8, 9]] = [0.95, 0.75, 0.8, 1.3]
    dist[[0, 1]] = [1.4, 1.6]  # the field's side line on the right
    bearings = []
    for y_post in (GOAL_WIDTH_M / 2, -GOAL_WIDTH_M / 2):
        a = np.arctan2(y_post - p.y_m, OPPONENT_GOAL_X_M - p.x_m) - p.theta_rad
        bearings.append(np.arctan2(np.sin(a), np.cos(a)))
    lo, hi = min(bearings), max(bearings)
    flags = (SLOT_CENTRES_RAD + SLOT_WIDTH_RAD / 2 >= lo) & (SLOT_CENTRES_RAD - SLOT_WIDTH_RAD / 2 <= hi)
    goal_dist = float(np.hypot(OPPONENT_GOAL_X_M - p.x_m, p.y_m))
    fs = FreeSpace(distances_m=dist, goal_flags=flags, goal_distance_m=goal_dist)
    perception = Perception(free_space=fs, believed_pose=p, ball_relative=(0.25, 0.1))
    if task == tw.TASK_DRIBBLE:
        d = tw.DecisionState(task=task, decision_seq=decision_seq, resolution=0, perception=perception,
                             action_code=tw.ACTION_DRIBBLE, direction_rad=float(SLOT_CENTRES_RAD[4]),
                             destination_xy_m=None, skill=4, episode=episode)
        return d
    if resolution == tw.HIGH:
        centres = tw.slot_centres_rad(tw.HIGH)
        w = np.convolve(dist, [0.25, 0.5, 0.25], mode="same")
        slot = int(np.argmax(w[1:-1]) + 1)
        reach = float(w[slot])
        level = np.zeros(0)
    else:
        from robot_side.tasks.obstacle import resolutions as res

        level = res.f_state(resolution)(res.finest_state(perception))
        occ = level[:tw.RESOLUTION_SLOTS[resolution]] > 0.5
        centres = tw.slot_centres_rad(resolution)
        order = np.argsort(np.abs(centres))
        slot = int(next((i for i in order if not occ[i]), order[0]))
        reach = 1.2
    a = p.theta_rad + centres[slot]
    dest = (p.x_m + reach * np.cos(a), p.y_m + reach * np.sin(a))
    return tw.DecisionState(
        task=task, decision_seq=decision_seq, resolution=resolution, perception=perception,
        level_state=level, action_code=slot, destination_xy_m=(float(dest[0]), float(dest[1])),
        direction_rad=float(centres[slot]), episode=episode)


class SampleRobot:
    """A stand-in task robot in the console's own process (``mrmc console --demo``): it keeps
    broadcasting one :func:`sample_decision` and stores the teacher's commands in ``folder``.

    The console names it in a lazy ``"module:Class"`` table, so teleop never imports the task
    domains; each console frame calls ``publish()``, then ``collect()``.
    """

    def __init__(self, session: Any, keys: Keys, *, task: str, folder: str | Path, resolution: int = tw.LOW,
                 speech: bool = False) -> None:
        self.databases = open_task_databases(folder, task)
        try:
            self.link = TaskRobotLink(session, keys, task=task, databases=self.databases,
                                      session_id="console-demo", speech=speech)
        except BaseException:
            self.databases.close()
            raise
        self.decision = sample_decision(task, resolution=resolution)
        self.received: list[ReceivedCommand] = []

    def publish(self) -> None:
        """Broadcast the sample decision (again)."""
        self.link.publish(self.decision)

    def collect(self) -> None:
        """Check and store the commands that arrived."""
        self.received.extend(self.link.poll())

    def summary(self) -> dict[str, Any]:
        return self.link.counters.as_dict() | {
            "stored": [{"kind": r.kind, "resolution": r.command.resolution} for r in self.received if r.accepted]}

    def __enter__(self) -> SampleRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.link.close()
        self.databases.close()
