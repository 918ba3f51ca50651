"""Correction reuse of the dribbling task (thesis 5.6.2, fig. 5.7): substitution above tau.

At each decision level the most similar demonstration is found (fig. 5.7 lines 1-10, the
core's :class:`~robot_side.mc.MostSimilarState` with the similarity of fig. 5.6) and its
action substitutes the model's only when its similarity is above tau = 0.9 (lines 11-16,
the core's :class:`~robot_side.mc.SubstitutionReuse`). A reused first-level Dribble whose
direction was left to the model goes on to the second level like a model Dribble.
"""

from __future__ import annotations

from dataclasses import dataclass

from robot_side.mc import ReuseContext, SubstitutionReuse
from robot_side.tasks.dribble.correction import (
    LEAVE_TO_MODEL,
    LEVEL_ACTION,
    LEVEL_DIRECTION,
    DribbleCorrections,
    decode_action,
)
from robot_side.tasks.dribble.model import DRIBBLE, DribbleModel
from robot_side.tasks.dribble.state import DribbleState

TAU = 0.9


@dataclass(frozen=True)
class DribbleDecision:
    """One decision point's outcome.

    Attributes:
        action: SHOOT or DRIBBLE (final).
        direction: the dribble direction slot (None for Shoot).
        action_source / direction_source: "model" or "correction" (direction_source None
            for Shoot).
        model_action: what fig. 5.4 chose.
        model_direction: what fig. 5.5 chooses in this state (always computed, for teachers
            and logs).
        action_similarity / direction_similarity: the most similar demonstration's
            similarity at each level (None: no demonstrations at that level).
        direction_from_action_level: the direction came with a reused first-level Dribble
            correction (not from the second level).
    """

    action: int
    direction: int | None
    action_source: str
    direction_source: str | None
    model_action: int
    model_direction: int
    action_similarity: float | None = None
    direction_similarity: float | None = None
    direction_from_action_level: bool = False


class DribbleMC:
    """The dribbling decisions: the Model alone (``corrections`` None) or M+C.

    Args:
        model: the hand-coded algorithms of figs. 5.4 and 5.5.
        corrections: the correction database (None: Model only).
        tau: the substitution threshold (0.9 in the thesis).
    """

    def __init__(self, model: DribbleModel | None = None, corrections: DribbleCorrections | None = None,
                 *, tau: float = TAU) -> None:
        self.model = model or DribbleModel()
        self.corrections = corrections
        self.tau = float(tau)
        self.substitution = SubstitutionReuse(threshold=self.tau)

    def _lookup(self, level: int, state: DribbleState):
        pol = None if self.corrections is None else self.corrections.policy(level)
        if pol is None:
            return None, None
        corr = pol.correction(state.vector())
        return corr, pol.last_similarity

    def decide(self, state: DribbleState, *, tick: int = 0) -> DribbleDecision:
        model_action = self.model.select_action(state)
        model_direction = self.model.select_direction(state)
        corr, sim_a = self._lookup(LEVEL_ACTION, state)
        r = self.substitution.reuse(ReuseContext(tick=tick, similarity=sim_a),
                                    (model_action, LEAVE_TO_MODEL), None if corr is None else tuple(corr))
        if r.applied:
            action, direction = decode_action(r.action)
            action_source = "correction"
        else:
            action, direction, action_source = model_action, None, "model"
        if action != DRIBBLE:
            return DribbleDecision(action, None, action_source, None, model_action, model_direction, sim_a, None)
        if direction is not None:
            return DribbleDecision(action, direction, action_source, "correction", model_action, model_direction,
                                   sim_a, sim_a, direction_from_action_level=True)
        corr_d, sim_d = self._lookup(LEVEL_DIRECTION, state)
        rd = self.substitution.reuse(ReuseContext(tick=tick, similarity=sim_d), model_direction,
                                     None if corr_d is None else round(float(corr_d[0])))
        return DribbleDecision(action, int(rd.action), action_source, "correction" if rd.applied else "model",
                               model_action, model_direction, sim_a, sim_d)
