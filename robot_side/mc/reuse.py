"""Correction *reuse*, the "plus" of M+C (thesis 3.4): f_reuse(z, a_model, a_corr) -> a.

Two fixed reuse functions, as the thesis uses them:

- :class:`AdditiveReuse` (case ii): the correction modifies the model's action,
  a = a_model (+) a_corr. The walk's (+) is its joint- or task-space mapping; the default is +.
- :class:`SubstitutionReuse` (case i): the correction replaces the model's action when the
  demonstration it came from is similar enough to the current state, else the model acts.

and two gates that wrap either one and decide *when* a correction is reused at all:

- :class:`EveryNthTick` (fixed-interval application, thesis fig. 4.15, N = 26 for the walk);
- :class:`AnomalyGate` (anomaly-gated application, fig. 4.16: only when a sensor leaves
  mu_s(t) +- K sigma_s(t), K = 3).

A correction of ``None`` ("no opinion") always leaves the model's action unchanged.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class ReuseContext:
    """What reuse and its gates may look at besides the two actions (the thesis's z).

    Attributes:
        tick: decision counter since the start (the walk's control tick).
        phase: discrete position in a periodic model, indexing a per-phase sensor model
            (the walk phase t); None where the domain has none.
        sensors: the (smoothed) sensor vector an anomaly test reads; None where unused.
        similarity: how similar the current state is to the demonstration the correction
            came from (e.g. :attr:`MostSimilarState.last_similarity`); None if unknown.
    """

    tick: int = 0
    phase: int | None = None
    sensors: np.ndarray | None = None
    similarity: float | None = None


@dataclass(frozen=True)
class Reused:
    """The outcome of f_reuse for one decision.

    Attributes:
        action: the final action a.
        applied: the correction contributed to ``action``.
        gate_open: every gate in the chain let the correction through (it may still be
            None, then ``applied`` is False).
        correction: the correction that went into ``action`` (a held one for
            ``EveryNthTick(hold=True)``), None when none was applied.
    """

    action: Any
    applied: bool
    gate_open: bool
    correction: Any | None = None


@runtime_checkable
class Reuse(Protocol):
    """f_reuse: combine the model's action and the correction policy's answer.

    ``reuse`` returns the action and what happened; calling the object returns the action
    only (the thesis's f_reuse(z, a_model, a_corr) -> a). ``is_open`` says before the
    correction policy is asked whether a correction would be reused at all (a gate's test;
    always True for an ungated reuse), so a caller asks the policy only when it matters.
    """

    def is_open(self, context: ReuseContext) -> bool:
        """Whether this decision may reuse a correction (the gates' test)."""
        ...

    def reuse(self, context: ReuseContext, a_model: Any, a_corr: Any | None) -> Reused:
        """The final action for this decision; ``a_corr`` None means no opinion."""
        ...

    def __call__(self, context: ReuseContext, a_model: Any, a_corr: Any | None) -> Any:
        ...


class _CallMixin:
    def __call__(self, context: ReuseContext, a_model: Any, a_corr: Any | None) -> Any:
        return self.reuse(context, a_model, a_corr).action  # type: ignore[attr-defined]

    def is_open(self, context: ReuseContext) -> bool:
        # Ungated: every decision may reuse a correction (the gates override this).
        return True


class AdditiveReuse(_CallMixin):
    """a = combine(a_model, a_corr); ``combine`` defaults to elementwise addition.

    ``combine`` is where a domain maps its correction into the model's action space (the
    walk's joint-space eqs. 4.1/4.2 or task-space FK/IK mapping).
    """

    def __init__(self, combine: Callable[[Any, Any], Any] | None = None) -> None:
        self.combine = combine

    def reuse(self, context: ReuseContext, a_model: Any, a_corr: Any | None) -> Reused:
        if a_corr is None:
            return Reused(a_model, applied=False, gate_open=True)
        if self.combine is None:
            return Reused(np.asarray(a_model, dtype=float) + np.asarray(a_corr, dtype=float), True, True, a_corr)
        return Reused(self.combine(a_model, a_corr), applied=True, gate_open=True, correction=a_corr)


class SubstitutionReuse(_CallMixin):
    """a = a_corr when ``context.similarity`` > ``threshold``, else a_model.

    With ``threshold`` None any correction substitutes (the policy did the similarity test
    itself, as :class:`~robot_side.mc.generalisers.MostSimilarState` does). With a threshold
    and an unknown similarity (None), the model acts: a substitution needs evidence.
    """

    def __init__(self, threshold: float | None = None) -> None:
        self.threshold = None if threshold is None else float(threshold)

    def reuse(self, context: ReuseContext, a_model: Any, a_corr: Any | None) -> Reused:
        if a_corr is None:
            return Reused(a_model, applied=False, gate_open=True)
        if self.threshold is not None and (context.similarity is None or not context.similarity > self.threshold):
            return Reused(a_model, applied=False, gate_open=True)
        return Reused(a_corr, applied=True, gate_open=True, correction=a_corr)


class EveryNthTick(_CallMixin):
    """Fixed-interval application: ``inner`` on ticks with tick % n == 0, the model otherwise.

    This is fig. 4.15 as written: the correction is added on the N-th tick and is 0 on the
    others. With ``hold=True`` the correction obtained on the N-th tick is instead applied on
    every tick until the next N-th (sample and hold); the gate is still open only on the
    N-th ticks (that is when the policy is asked).
    """

    def __init__(self, inner: Reuse, n: int, *, hold: bool = False) -> None:
        if int(n) < 1:
            raise ValueError(f"EveryNthTick needs n >= 1, got {n}")
        self.inner = inner
        self.n = int(n)
        self.hold = bool(hold)
        self._held: Any | None = None

    def is_open(self, context: ReuseContext) -> bool:
        return context.tick % self.n == 0

    def reuse(self, context: ReuseContext, a_model: Any, a_corr: Any | None) -> Reused:
        if not self.is_open(context):
            if self.hold and self._held is not None:
                r = self.inner.reuse(context, a_model, self._held)
                return Reused(r.action, applied=r.applied, gate_open=False, correction=r.correction)
            return Reused(a_model, applied=False, gate_open=False)
        self._held = a_corr
        return self.inner.reuse(context, a_model, a_corr)


class AnomalyGate(_CallMixin):
    """Anomaly-gated application: ``inner`` only when a watched sensor leaves mu +- K sigma.

    Args:
        inner: the reuse applied when the gate is open.
        mu: (S,) or (T, S) normal sensor means; with (T, S) row ``context.phase % T`` is used.
        sigma: same shape as ``mu``, the standard deviations.
        k: the band half-width in sigmas (3 in the thesis, "99 % of the variance").
        watch: indices into the sensor vector the test reads (default: all).

    The test is strict (|s - mu| > K sigma opens the gate), so a sensor exactly on the band
    edge is normal. A context without sensors, or a (T, S) model without a phase, keeps the
    gate closed: without evidence of an anomaly the model acts alone.
    """

    def __init__(self, inner: Reuse, mu: np.ndarray, sigma: np.ndarray, k: float = 3.0,
                 *, watch: Sequence[int] | None = None) -> None:
        mu = np.asarray(mu, dtype=float)
        sigma = np.asarray(sigma, dtype=float)
        if mu.shape != sigma.shape or mu.ndim not in (1, 2):
            raise ValueError(f"mu {mu.shape} and sigma {sigma.shape} must both be (S,) or (T, S)")
        if np.any(sigma < 0) or not np.all(np.isfinite(sigma)):
            raise ValueError("sigma must be finite and >= 0")
        if not float(k) > 0:
            raise ValueError(f"k must be > 0, got {k}")
        self.inner = inner
        self.k = float(k)
        width = mu.shape[-1]
        self.watch = np.arange(width) if watch is None else np.asarray(list(watch), dtype=int)
        if self.watch.size == 0 or self.watch.min() < 0 or self.watch.max() >= width:
            raise ValueError(f"watch indices {list(self.watch)} must be in 0..{width - 1}")
        # Pre-slice the watched columns so the per-tick test touches only what it needs.
        self._lo = (mu - self.k * sigma)[..., self.watch]
        self._hi = (mu + self.k * sigma)[..., self.watch]
        self._per_phase = mu.ndim == 2

    def is_open(self, context: ReuseContext) -> bool:
        if context.sensors is None:
            return False
        if self._per_phase:
            if context.phase is None:
                return False
            row = context.phase % self._lo.shape[0]
            lo, hi = self._lo[row], self._hi[row]
        else:
            lo, hi = self._lo, self._hi
        s = np.asarray(context.sensors, dtype=float)[self.watch]
        return bool(np.any((s < lo) | (s > hi)))

    def reuse(self, context: ReuseContext, a_model: Any, a_corr: Any | None) -> Reused:
        if not self.is_open(context):
            return Reused(a_model, applied=False, gate_open=False)
        return self.inner.reuse(context, a_model, a_corr)
