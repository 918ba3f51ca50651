"""Multi-Resolution M+C (thesis 3.5): resolutions, the arbitrator, and training records.

A :class:`Resolution` is one M+C instance at a detail level: ``f_state`` maps the finest
state to this level's state, ``f_action`` maps this level's action to the finest action, and
it has its own model, its correction policy (conventionally a
:class:`~robot_side.mc.generalisers.MostSimilarState` with the level's similarity and
threshold) and its elaboration policy (a ``MostSimilarState`` over *finest* states of the
elaborate commands given at this level; any non-None answer means "elaborate").

:class:`Arbitrator` executes as in thesis figure 3.4: start at the most abstract resolution;
a similar enough correction replaces the model's action; otherwise a similar enough
elaboration moves to the next finer resolution and decides again; otherwise the level's
model acts. :func:`record_correct` / :func:`record_elaborate` store the teacher's feedback
of figure 3.3 in a :class:`~robot_side.mc.demonstrations.DemonstrationDatabase`, and
:func:`policies_from_database` builds the per-level policies back from it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from robot_side.mc.correction import CorrectionPolicy
from robot_side.mc.demonstrations import CORRECT, ELABORATE, DemonstrationDatabase
from robot_side.mc.generalisers import MostSimilarState
from robot_side.mc.model import Model


@dataclass(frozen=True)
class Resolution:
    """One detail resolution r_k: <S_r, A_r, f_state, f_action, model, corrections, elaborations>.

    Attributes:
        name: the level's name (e.g. "low", "medium", "high").
        f_state: finest state -> this level's state vector.
        f_action: this level's action -> the finest action.
        model: the level's default controller.
        corrections: the level's correction policy (None: no demonstrations yet).
        elaborations: the level's elaboration policy over finest states (None: never elaborate).
    """

    name: str
    f_state: Callable[[Any], np.ndarray]
    f_action: Callable[[Any], Any]
    model: Model
    corrections: CorrectionPolicy | None = None
    elaborations: CorrectionPolicy | None = None


@dataclass(frozen=True)
class Decision:
    """What the arbitrator decided for one decision point.

    Attributes:
        action: the finest action to execute.
        resolution: index of the resolution that produced it (0 = most abstract).
        source: ``"correction"`` (a demonstration replaced the model) or ``"model"``.
        path: the resolutions visited, in order (elaborations move along it).
        similarity: the correction's similarity when the policy reports one
            (``last_similarity``), else None.
    """

    action: Any
    resolution: int
    source: str
    path: tuple[int, ...]
    similarity: float | None = None


class Arbitrator:
    """pi_arbitrator and the execution of thesis figure 3.4 over ``resolutions`` (coarse to fine)."""

    def __init__(self, resolutions: Sequence[Resolution]) -> None:
        if not resolutions:
            raise ValueError("an arbitrator needs at least one resolution")
        self.resolutions = tuple(resolutions)

    def decide(self, finest_state: Any) -> Decision:
        path = []
        for r, res in enumerate(self.resolutions):
            path.append(r)
            state = res.f_state(finest_state)
            if res.corrections is not None:
                corr = res.corrections.correction(state)
                if corr is not None:
                    sim = getattr(res.corrections, "last_similarity", None)
                    return Decision(res.f_action(corr), r, "correction", tuple(path), sim)
            finer = r + 1 < len(self.resolutions)
            if finer and res.elaborations is not None and res.elaborations.correction(
                    np.asarray(finest_state, dtype=float)) is not None:
                continue  # elaborate: go to the next finer resolution and decide again
            return Decision(res.f_action(res.model.pi_model(state)), r, "model", tuple(path))
        raise AssertionError("unreachable: the finest resolution always decides")


def record_correct(db: DemonstrationDatabase, resolution: int, state: np.ndarray, action: np.ndarray, *,
                   session: str, t_ns: int = 0, tick: int = -1) -> None:
    """Fig. 3.3 line 15: store a correct command with the state at its resolution."""
    db.append(state=state, action=action, resolution=resolution, kind=CORRECT, session=session, t_ns=t_ns, tick=tick)


def record_elaborate(db: DemonstrationDatabase, resolution: int, finest_state: np.ndarray, *,
                     session: str, t_ns: int = 0, tick: int = -1) -> None:
    """Fig. 3.3 line 9: store an elaborate command given at ``resolution`` with the finest state."""
    db.append(state=finest_state, action=None, resolution=resolution, kind=ELABORATE, session=session,
              t_ns=t_ns, tick=tick)


def policies_from_database(db: DemonstrationDatabase, resolution: int, *, state_names: Sequence[str],
                           action_names: Sequence[str], finest_state_names: Sequence[str],
                           correction_threshold: float, elaboration_threshold: float,
                           similarity: str = "exp_euclidean", similarity_params: dict[str, Any] | None = None,
                           ) -> tuple[MostSimilarState | None, MostSimilarState | None]:
    """(corrections, elaborations) of one resolution as most-similar-state lookups (None if empty)."""
    corr = db.query(resolution=resolution, kind=CORRECT)
    elab = db.query(resolution=resolution, kind=ELABORATE)
    corrections = None if len(corr) == 0 else MostSimilarState(
        states=corr.states, actions=corr.actions, state_names=state_names, action_names=action_names,
        threshold=correction_threshold, similarity=similarity, similarity_params=similarity_params)
    elaborations = None if len(elab) == 0 else MostSimilarState(
        states=elab.states, actions=np.zeros((len(elab), 1)), state_names=finest_state_names,
        action_names=("elaborate",), threshold=elaboration_threshold, similarity=similarity,
        similarity_params=similarity_params)
    return corrections, elaborations
