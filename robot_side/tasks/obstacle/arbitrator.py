"""MRM+C for obstacle avoidance: the databases, the execution modes, training (fig. 3.3).

Execution (fig. 3.4) is :class:`robot_side.mc.multires.Arbitrator` over this domain's
:class:`~robot_side.mc.multires.Resolution` s. The eight modes of thesis 7.3:

==========  ====================  ============  =============
mode        resolutions           corrections   elaborations
==========  ====================  ============  =============
low_m       low                   no            -
low_mc      low                   yes           -
med_m       medium                no            -
med_mc      medium                yes           -
high_m      high                  no            -
high_mc     high                  yes           -
mrte        low, medium, high     no            yes
mrmc        low, medium, high     yes           yes
==========  ====================  ============  =============

MRTE ("multi-resolution task execution using only the hand coded algorithms", thesis 7.3)
keeps the arbitrator the teacher trained (the elaboration database picks the resolution, as
in MRM+C) but never reuses a correction: every action comes from a level's model.

Databases: one correction database per resolution (states at that resolution) and one
elaboration database (states in the finest representation, ``resolution`` = the level the
elaborate command was given at), each a :class:`~robot_side.mc.DemonstrationDatabase` file.
Reuse at low and medium is substitution above the level's threshold (fig. 3.4); at high the
substituted destination is clipped to the current free space (:class:`FreeSpaceReuse`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from robot_side.mc import DemonstrationDatabase, MostSimilarState
from robot_side.link.task_wire import CORRECT, ELABORATE, ObstacleFeedback
from robot_side.mc.multires import (
    Arbitrator,
    Decision,
    Resolution,
    record_correct,
    record_elaborate,
)
from robot_side.tasks.databases import (
    OBSTACLE_CORRECTION_FILES,
    OBSTACLE_ELABORATION_FILE,
    database_paths,
    layout_path,
)
from robot_side.tasks.obstacle import resolutions as R
from robot_side.tasks.obstacle.models import model_for

MODES: tuple[str, ...] = ("low_m", "low_mc", "med_m", "med_mc", "high_m", "high_mc", "mrte", "mrmc")
MODE_LEVELS: dict[str, tuple[int, ...]] = {
    "low_m": (R.LOW,), "low_mc": (R.LOW,), "med_m": (R.MEDIUM,), "med_mc": (R.MEDIUM,),
    "high_m": (R.HIGH,), "high_mc": (R.HIGH,), "mrte": (R.LOW, R.MEDIUM, R.HIGH),
    "mrmc": (R.LOW, R.MEDIUM, R.HIGH),
}
MODE_CORRECTIONS: dict[str, bool] = {m: m.endswith("_mc") or m == "mrmc" for m in MODES}
MODE_ELABORATIONS: dict[str, bool] = {m: m in ("mrte", "mrmc") for m in MODES}
# Which database a mode's training fills: single-resolution M+C trains its own level; MRTE
# and MRM+C share one multi-resolution session (MRTE uses only its elaborations).
TRAINED_BY: dict[str, str | None] = {
    "low_m": None, "low_mc": "low_mc", "med_m": None, "med_mc": "med_mc", "high_m": None,
    "high_mc": "high_mc", "mrte": "mrmc", "mrmc": "mrmc",
}

# The files are the one task-database layout's (robot_side.tasks.databases).
DB_FILES: tuple[str, ...] = OBSTACLE_CORRECTION_FILES
ELABORATION_FILE = OBSTACLE_ELABORATION_FILE


def database_meta(resolution: int | None) -> dict[str, object]:
    """The header of a new database: which one it is and what its states and actions are
    (``None``: the elaboration database, states in the finest representation)."""
    meta: dict[str, object] = {"task": "obstacle_avoidance", "domain": "obstacle"}
    if resolution is None:
        return {**meta, "database": "elaboration", "resolution": "finest",
                "state_names": list(R.FINEST_STATE_NAMES)}
    return {**meta, "database": "correction", "resolution": R.RESOLUTION_NAMES[resolution],
            "state_names": list(R.resolution_state_names(resolution)),
            "action_names": list(R.ACTION_NAMES[resolution])}


class ObstacleDatabases:
    """The per-resolution correction databases and the elaboration database in ``folder``."""

    def __init__(self, folder: str | Path, *, readonly: bool = False) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        corr_paths, elab_path = database_paths(self.folder, "obstacle")
        opened: list[DemonstrationDatabase] = []
        try:
            for r, path in enumerate(corr_paths):
                opened.append(DemonstrationDatabase(layout_path(path, readonly=readonly), meta=database_meta(r),
                                                    readonly=readonly))
            self.elaborations = DemonstrationDatabase(layout_path(elab_path, readonly=readonly),
                                                      meta=database_meta(None), readonly=readonly)
        except BaseException:
            for db in opened:
                db.close()
            raise
        self.corrections = tuple(opened)
        self._policies: dict[int, tuple[MostSimilarState | None, MostSimilarState | None]] = {}

    def __enter__(self) -> ObstacleDatabases:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        for db in self.corrections:
            db.close()
        self.elaborations.close()

    def record_correct(self, level: int, state: np.ndarray, action: np.ndarray, *, session: str,
                       t_ns: int = 0, tick: int = -1) -> None:
        record_correct(self.corrections[level], level, state, action, session=session, t_ns=t_ns, tick=tick)
        self._policies.pop(level, None)

    def record_elaborate(self, level: int, finest: np.ndarray, *, session: str, t_ns: int = 0,
                         tick: int = -1) -> None:
        record_elaborate(self.elaborations, level, finest, session=session, t_ns=t_ns, tick=tick)
        self._policies.pop(level, None)

    def counts(self) -> dict[str, int]:
        out = {f"correct_{R.RESOLUTION_NAMES[r]}": len(self.corrections[r]) for r in range(3)}
        for r in range(3):
            out[f"elaborate_{R.RESOLUTION_NAMES[r]}"] = len(self.elaborations.query(resolution=r, kind=ELABORATE))
        return out

    def policies(self, level: int) -> tuple[MostSimilarState | None, MostSimilarState | None]:
        """(corrections, elaborations) of ``level`` as most-similar-state lookups (None if empty)."""
        if level not in self._policies:
            corr = self.corrections[level].query(resolution=level, kind=CORRECT)
            elab = self.elaborations.query(resolution=level, kind=ELABORATE)
            c = None if len(corr) == 0 else MostSimilarState(
                states=corr.states, actions=corr.actions, state_names=R.resolution_state_names(level),
                action_names=R.ACTION_NAMES[level], threshold=R.CORRECTION_THRESHOLDS[level],
                similarity=R.SIMILARITY_NAMES[level])
            if c is not None and level == R.HIGH:
                c = FreeSpaceReuse(c)
            e = None if len(elab) == 0 else MostSimilarState(
                states=elab.states, actions=np.zeros((len(elab), 1)), state_names=R.FINEST_STATE_NAMES,
                action_names=("elaborate",), threshold=R.ELABORATION_THRESHOLD,
                similarity=R.ELABORATION_SIMILARITY)
            self._policies[level] = (c, e)
        return self._policies[level]


class FreeSpaceReuse:
    """The high resolution's correction reuse: the most similar correction above the
    threshold (fig. 3.4 lines 5-14), its destination clipped to the free space the robot
    sees now (:func:`resolutions.clip_to_free_space`); no reuse when nothing is left."""

    def __init__(self, inner: MostSimilarState) -> None:
        self.inner = inner
        self.states = inner.states
        self.last_similarity: float | None = None

    def correction(self, state: np.ndarray) -> np.ndarray | None:
        action = self.inner.correction(state)
        self.last_similarity = getattr(self.inner, "last_similarity", None)
        if action is None:
            return None
        return R.clip_to_free_space(state, action)


class Teacher(Protocol):
    """Whoever watches training: the scripted teacher, or the console's human."""

    def review(self, level: int, level_state: np.ndarray, level_action: np.ndarray,
               finest_action: np.ndarray, *, can_elaborate: bool, reused: bool = False) -> ObstacleFeedback | None:
        """None to let the action stand, else a correct or elaborate :class:`ObstacleFeedback`.
        ``reused``: the action is a reused correction, not the model's (at execution a
        correction at this level is found before any elaboration, fig. 3.4, so only a new
        correction replaces it)."""
        ...


class ObstacleMRMC:
    """One mode's controller: ``decide`` (fig. 3.4) and ``train_decision`` (fig. 3.3)."""

    def __init__(self, mode: str, databases: ObstacleDatabases | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f"mode {mode!r}: one of {MODES}")
        self.mode = mode
        self.levels = MODE_LEVELS[mode]
        self.databases = databases
        self.models = {r: model_for(r) for r in self.levels}
        self.f_states = {r: R.f_state(r) for r in self.levels}
        self.f_actions = {r: R.f_action(r) for r in self.levels}

    def resolutions(self) -> list[Resolution]:
        out = []
        for r in self.levels:
            corr = elab = None
            if self.databases is not None:
                c, e = self.databases.policies(r)
                corr = c if MODE_CORRECTIONS[self.mode] else None
                elab = e if MODE_ELABORATIONS[self.mode] else None
            out.append(Resolution(R.RESOLUTION_NAMES[r], self.f_states[r], self.f_actions[r], self.models[r], corr, elab))
        return out

    def decide(self, finest: np.ndarray) -> Decision:
        """Fig. 3.4; the Decision's ``resolution`` and ``path`` hold absolute levels (0 = low)."""
        d = Arbitrator(self.resolutions()).decide(finest)
        return Decision(d.action, self.levels[d.resolution], d.source,
                        tuple(self.levels[i] for i in d.path), d.similarity)

    def train_decision(self, finest: np.ndarray, teacher: Teacher, *, session: str, t_ns: int = 0,
                       tick: int = -1) -> Decision:
        """Fig. 3.3 with correction reuse interleaved (thesis 3.5.6: "in the real world
        experimentation, the correction reuse is used in conjunction with the correction
        delivery"): the robot decides as in fig. 3.4 level by level; at the level it acts on,
        the teacher may correct (stored at this level) or elaborate (stored with the finest
        state; the robot goes one resolution finer and decides again)."""
        if self.databases is None:
            raise ValueError("training needs databases")
        uses_corr, uses_elab = MODE_CORRECTIONS[self.mode], MODE_ELABORATIONS[self.mode]
        path: list[int] = []
        k = 0
        while True:
            level = self.levels[k]
            path.append(level)
            finer = k + 1 < len(self.levels)
            state = self.f_states[level](finest)
            corr, elab = self.databases.policies(level)
            action, source = None, "model"
            if uses_corr and corr is not None:
                action = corr.correction(state)
                source = "correction" if action is not None else "model"
            if action is None and uses_elab and finer and elab is not None and elab.correction(finest) is not None:
                k += 1
                continue
            if action is None:
                action = self.models[level].pi_model(state)
            fb = teacher.review(level, state, action, self.f_actions[level](action),
                                can_elaborate=finer and uses_elab, reused=source == "correction")
            if fb is not None and fb.kind == ELABORATE and finer:
                self.databases.record_elaborate(level, finest, session=session, t_ns=t_ns, tick=tick)
                k += 1
                continue
            if fb is not None and fb.kind == CORRECT and fb.action is not None:
                action = np.asarray(fb.action, dtype=float)
                source = "correction"
                if uses_corr:
                    self.databases.record_correct(level, state, action, session=session, t_ns=t_ns, tick=tick)
            return Decision(self.f_actions[level](action), level, source, tuple(path))


class ReplayTeacher:
    """A Teacher that gives recorded feedback in order (None entries let the action stand);
    it also logs what it was shown, ``(level, level_action)`` per review (tests, replays)."""

    def __init__(self, feedback: list[ObstacleFeedback | None]) -> None:
        self.feedback = list(feedback)
        self.shown: list[tuple[int, np.ndarray]] = []

    def review(self, level: int, level_state: np.ndarray, level_action: np.ndarray,
               finest_action: np.ndarray, *, can_elaborate: bool, reused: bool = False) -> ObstacleFeedback | None:
        self.shown.append((level, np.asarray(level_action, dtype=float).copy()))
        return self.feedback.pop(0) if self.feedback else None
