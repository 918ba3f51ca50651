"""The *model* of M+C (thesis 3.2): a hand-coded or otherwise available policy pi_model: Z -> A.

The model covers as much of the state space as it can, as simply as it can, and may be a
black box. The walk's model is the open-loop playback of a captured walk cycle
(:class:`robot_side.walk.playback.OpenLoopPlayback`); a task domain's model is its
hand-coded algorithm at one resolution.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class Model(Protocol):
    """pi_model: the default controller of an M+C instance.

    A model may keep internal state (a playback phase, a plan); ``pi_model`` must not block.
    """

    def pi_model(self, state: Any) -> Any:
        """The model's action for ``state`` (an action in the domain's action space)."""
        ...


class FunctionModel:
    """A ``Model`` made from a plain function (for task domains and tests)."""

    def __init__(self, fn: Callable[[Any], Any]) -> None:
        self._fn = fn

    def pi_model(self, state: Any) -> Any:
        return self._fn(state)
