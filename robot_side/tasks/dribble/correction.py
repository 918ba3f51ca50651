"""The correction database of the dribbling task (thesis 5.2.3, 5.6.1), both decision levels.

One :class:`~robot_side.mc.demonstrations.DemonstrationDatabase` holds the teacher's
corrections as raw state-action pairs (no policy is learned from them, thesis 5.2.3). The
database's ``resolution`` stamp carries the decision level:

- level 0, :data:`LEVEL_ACTION` (action selection): action = [code, dir] with code
  SHOOT (0) or DRIBBLE (1); for a Dribble, dir is the dribble direction slot the teacher gave
  or :data:`LEAVE_TO_MODEL` (-1): "dribble, but let the direction algorithm (fig. 5.5) pick
  where"; for a Shoot, dir is -1.
- level 1, :data:`LEVEL_DIRECTION` (dribble direction selection): action = [dir].

The state is always S = <dist_1..15 (cm), goal_1..15> (30 values).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robot_side.mc import CORRECT, DemonstrationDatabase, MostSimilarState
from robot_side.link.field_geometry import N_SLOTS
from robot_side.tasks.databases import layout_path
from robot_side.tasks.dribble.model import DRIBBLE, SHOOT
from robot_side.tasks.dribble.similarity import SIMILARITY_NAME
from robot_side.tasks.dribble.state import STATE_NAMES, DribbleState

LEVEL_ACTION = 0
LEVEL_DIRECTION = 1
LEVEL_NAMES = {LEVEL_ACTION: "action", LEVEL_DIRECTION: "direction"}
LEAVE_TO_MODEL = -1
ACTION_LEVEL_NAMES = ("action_code", "dir_slot")
DIRECTION_LEVEL_NAMES = ("dir_slot",)

DATABASE_META = {
    "domain": "dribble",
    "state_names": list(STATE_NAMES),
    "levels": {
        str(LEVEL_ACTION): {"name": "action", "action_names": list(ACTION_LEVEL_NAMES),
                            "codes": {"shoot": SHOOT, "dribble": DRIBBLE}, "leave_to_model": LEAVE_TO_MODEL},
        str(LEVEL_DIRECTION): {"name": "direction", "action_names": list(DIRECTION_LEVEL_NAMES)},
    },
}


def _check_direction(direction: int | None) -> int:
    if direction is None:
        return LEAVE_TO_MODEL
    d = int(direction)
    if not 0 <= d < N_SLOTS:
        raise ValueError(f"dribble direction slot {direction} is not in 0..{N_SLOTS - 1}")
    return d


class DribbleCorrections:
    """The teacher's corrections at both levels, and the most-similar-state lookups over them.

    Args:
        db: an open (appendable, or read-only for execution) demonstration database.
        session: the session id stamped on new records.
    """

    def __init__(self, db: DemonstrationDatabase, *, session: str = "") -> None:
        self.db = db
        self.session = session
        self._cache: dict[int, tuple[int, MostSimilarState | None]] = {}

    @classmethod
    def open(cls, path: str | Path, *, session: str = "", readonly: bool = False) -> DribbleCorrections:
        """Open or create the database at ``path`` (close with :meth:`close` or ``with``); in a
        session folder ``path`` is ``<folder>/DRIBBLE_CORRECTION_FILE`` (robot_side.tasks.databases)."""
        return cls(DemonstrationDatabase(layout_path(path, readonly=readonly), meta=DATABASE_META, readonly=readonly),
                   session=session)

    def __enter__(self) -> DribbleCorrections:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.db.close()

    def record_action(self, state: DribbleState, action: int, direction: int | None = None, *,
                      t_ns: int = 0, tick: int = -1) -> None:
        """A first-level correction: Shoot, or Dribble with a direction or left to the model."""
        if action not in (SHOOT, DRIBBLE):
            raise ValueError(f"action code {action} is neither SHOOT ({SHOOT}) nor DRIBBLE ({DRIBBLE})")
        if action == SHOOT and direction is not None:
            raise ValueError("a Shoot correction has no dribble direction")
        d = _check_direction(direction)
        self.db.append(state=state.vector(), action=[float(action), float(d)], resolution=LEVEL_ACTION,
                       kind=CORRECT, session=self.session, t_ns=t_ns, tick=tick)

    def record_direction(self, state: DribbleState, direction: int, *, t_ns: int = 0, tick: int = -1) -> None:
        """A second-level correction: the dribble direction slot."""
        d = _check_direction(direction)
        self.db.append(state=state.vector(), action=[float(d)], resolution=LEVEL_DIRECTION,
                       kind=CORRECT, session=self.session, t_ns=t_ns, tick=tick)

    def count(self, level: int) -> int:
        return len(self.db.query(resolution=level, kind=CORRECT))

    def counts(self) -> dict[str, int]:
        return {LEVEL_NAMES[lv]: self.count(lv) for lv in (LEVEL_ACTION, LEVEL_DIRECTION)}

    def policy(self, level: int) -> MostSimilarState | None:
        """The most-similar-state lookup over the level's corrections (None: none yet).

        Its own threshold is below any similarity, so it always names the most similar
        demonstration and its similarity; the tau test is the reuse's (fig. 5.7 lines 12-16).
        Of equally similar demonstrations the newest wins.
        """
        n = len(self.db)
        cached = self._cache.get(level)
        if cached is not None and cached[0] == n:
            return cached[1]
        demos = self.db.query(resolution=level, kind=CORRECT)
        pol = None
        if len(demos):
            # Newest first: fig. 5.7's strict '>' keeps the first of equally similar
            # demonstrations, and of those the teacher's latest word must win (it corrected the
            # reuse of the older one). In the thesis's noisy states exact ties never occur; in a
            # noise-free simulation they are the rule.
            pol = MostSimilarState(
                states=demos.states[::-1], actions=demos.actions[::-1], state_names=STATE_NAMES,
                action_names=ACTION_LEVEL_NAMES if level == LEVEL_ACTION else DIRECTION_LEVEL_NAMES,
                threshold=-1.0, similarity=SIMILARITY_NAME)
        self._cache[level] = (n, pol)
        return pol


def decode_action(action: np.ndarray) -> tuple[int, int | None]:
    """(code, direction or None) of a first-level demonstration action."""
    code = round(float(action[0]))
    d = round(float(action[1]))
    return code, (None if d == LEAVE_TO_MODEL or code != DRIBBLE else d)
