"""The thesis's generalisers, each a :class:`~robot_side.mc.correction.CorrectionPolicy`.

- :class:`NormalFitPerBin`: a normal fit of each correction component per integer sensor
  bin; the mean is the correction (thesis 4.4.1, fig. 4.14).
- :class:`LocallyWeightedRegression`: a Gaussian-kernel average over a Mahalanobis distance,
  eqs. 4.9/4.10, optionally partitioned by a discrete key (the walk phase t) (thesis 4.4.2).
- :class:`MostSimilarState`: the action of the most similar demonstrated state, if its
  similarity is above a threshold (thesis fig. 3.4; the task domains of chapters 5-7).
- :class:`LinearCoupling`: a hand-tuned C = A X + B (thesis 4.4.1, the benchmark case (b)).

All four are built from plain arrays (``states`` (N, D), ``corrections`` (N, A)); which
state and action components those are is named by ``state_names`` / ``action_names`` and
is the domain's business.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from robot_side.common.lazy import ResolveError, resolve


def _names(names: Sequence[str], width: int, what: str) -> tuple[str, ...]:
    names = tuple(str(n) for n in names)
    if len(names) != width:
        raise ValueError(f"{what} has {len(names)} names for width {width}")
    return names


def _as_2d(x: np.ndarray, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"{what} must be (N, D), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be finite")
    return a


# -- normal fits per sensor bin -----------------------------------------------------------


class NormalFitPerBin:
    """Per output j, a normal N(mu, sigma) of the corrections in each integer bin of one input.

    Output j reads input column ``input_for_output[j]`` (the walk: AccX -> both roll
    corrections, AccY -> both pitch corrections). A reading falls into bin
    ``round(x) - bin_low``; readings beyond the scale go to the edge bins (a saturated sensor
    reads its edge value too).

    Bins with fewer than ``min_points`` corrections are *unpopulated*. ``empty="nearest"``
    (default) answers them with the mean of the nearest populated bin of that output (ties
    go to the bin nearer the scale's middle): the thesis warns that a sudden change in the
    correction jerks the robot, and a hole in the table would be one. ``empty="none"``
    answers no opinion whenever any output's bin is unpopulated. An output with no populated
    bin at all always gives no opinion.

    ``means`` (A, B), ``stds`` (A, B) and ``counts`` (A, B) are kept for plots (fig. 4.14).
    """

    kind = "normal_fit_per_bin"

    def __init__(self, *, state_names: Sequence[str], action_names: Sequence[str],
                 input_for_output: Sequence[int], bin_low: int, means: np.ndarray, stds: np.ndarray,
                 counts: np.ndarray, min_points: int = 3, empty: str = "nearest") -> None:
        self.means = np.asarray(means, dtype=float)
        self.stds = np.asarray(stds, dtype=float)
        self.counts = np.asarray(counts, dtype=np.int64)
        if self.means.ndim != 2 or self.means.shape != self.stds.shape or self.means.shape != self.counts.shape:
            raise ValueError("means, stds and counts must be (A, B) arrays of one shape")
        n_out, n_bins = self.means.shape
        self.action_names = _names(action_names, n_out, "action_names")
        self.state_names = tuple(str(n) for n in state_names)
        self.input_for_output = tuple(int(c) for c in input_for_output)
        if len(self.input_for_output) != n_out or any(not 0 <= c < len(self.state_names) for c in self.input_for_output):
            raise ValueError(f"input_for_output {self.input_for_output} must name one of "
                             f"{len(self.state_names)} state columns per output ({n_out})")
        if empty not in ("nearest", "none"):
            raise ValueError(f"empty must be 'nearest' or 'none', got {empty!r}")
        if int(min_points) < 1:
            raise ValueError(f"min_points must be >= 1, got {min_points}")
        self.bin_low = int(bin_low)
        self.n_bins = int(n_bins)
        self.min_points = int(min_points)
        self.empty = empty
        self.provenance: dict[str, Any] = {}
        self.populated = self.counts >= self.min_points
        table = np.where(self.populated, self.means, np.nan)
        if empty == "nearest":
            table = np.array([_fill_nearest(row, ok) for row, ok in zip(table, self.populated)])
        self.table = table
        # Python lists: a scalar query then costs a few list lookups, not numpy calls.
        self._rows = table.tolist()
        self._cols = self.input_for_output

    @classmethod
    def fit(cls, states: np.ndarray, corrections: np.ndarray, *, state_names: Sequence[str],
            action_names: Sequence[str], input_for_output: Sequence[int] | None = None,
            bin_low: int = -128, bin_high: int = 127, min_points: int = 3,
            empty: str = "nearest") -> NormalFitPerBin:
        """Fit from ``states`` (N, D) sensor readings on the integer scale and ``corrections`` (N, A)."""
        s = _as_2d(states, "states")
        c = _as_2d(corrections, "corrections")
        if s.shape[0] != c.shape[0]:
            raise ValueError(f"states ({s.shape[0]}) and corrections ({c.shape[0]}) differ in length")
        if input_for_output is None:
            if s.shape[1] != c.shape[1]:
                raise ValueError("input_for_output is needed when state and correction widths differ")
            input_for_output = tuple(range(c.shape[1]))
        if bin_high < bin_low:
            raise ValueError(f"bin_high {bin_high} < bin_low {bin_low}")
        n_bins = int(bin_high) - int(bin_low) + 1
        n_out = c.shape[1]
        means = np.zeros((n_out, n_bins))
        stds = np.zeros((n_out, n_bins))
        counts = np.zeros((n_out, n_bins), dtype=np.int64)
        for j, col in enumerate(input_for_output):
            b = np.clip(np.rint(s[:, col]).astype(np.int64) - int(bin_low), 0, n_bins - 1)
            n = np.bincount(b, minlength=n_bins)
            tot = np.bincount(b, weights=c[:, j], minlength=n_bins)
            sq = np.bincount(b, weights=c[:, j] ** 2, minlength=n_bins)
            with np.errstate(invalid="ignore", divide="ignore"):
                mu = np.where(n > 0, tot / np.maximum(n, 1), 0.0)
                var = np.where(n > 0, sq / np.maximum(n, 1) - mu * mu, 0.0)
            means[j], stds[j], counts[j] = mu, np.sqrt(np.maximum(var, 0.0)), n
        return cls(state_names=state_names, action_names=action_names, input_for_output=input_for_output,
                   bin_low=bin_low, means=means, stds=stds, counts=counts, min_points=min_points, empty=empty)

    def bin_of(self, value: float) -> int:
        """The bin index a reading falls into."""
        b = int(math.floor(float(value) + 0.5)) - self.bin_low
        return 0 if b < 0 else (self.n_bins - 1 if b >= self.n_bins else b)

    def correction(self, state: np.ndarray) -> np.ndarray | None:
        out = []
        last = self.n_bins - 1
        for row, col in zip(self._rows, self._cols):
            # round half up, as bin_of; inlined because this runs every tick.
            b = math.floor(float(state[col]) + 0.5) - self.bin_low
            v = row[0 if b < 0 else (min(b, last))]
            if v != v:  # NaN: unpopulated (empty="none") or an output never demonstrated
                return None
            out.append(v)
        return np.array(out)

    def correction_batch(self, states: np.ndarray) -> np.ndarray:
        """(N, A) corrections for (N, D) states; rows with no opinion are NaN."""
        s = _as_2d(states, "states")
        out = np.empty((s.shape[0], len(self._cols)))
        for j, col in enumerate(self._cols):
            b = np.clip(np.floor(s[:, col] + 0.5).astype(np.int64) - self.bin_low, 0, self.n_bins - 1)
            out[:, j] = self.table[j, b]
        out[np.any(np.isnan(out), axis=1)] = np.nan
        return out

    def to_params(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        params = {"input_for_output": list(self.input_for_output), "bin_low": self.bin_low,
                  "min_points": self.min_points, "empty": self.empty}
        return params, {"means": self.means, "stds": self.stds, "counts": self.counts}

    @classmethod
    def from_params(cls, params: dict[str, Any], arrays: dict[str, np.ndarray], *,
                    state_names: tuple[str, ...], action_names: tuple[str, ...]) -> NormalFitPerBin:
        return cls(state_names=state_names, action_names=action_names,
                   input_for_output=params["input_for_output"], bin_low=params["bin_low"],
                   means=arrays["means"], stds=arrays["stds"], counts=arrays["counts"],
                   min_points=params.get("min_points", 3), empty=params.get("empty", "nearest"))


def _fill_nearest(row: np.ndarray, ok: np.ndarray) -> np.ndarray:
    if not ok.any():
        return np.full_like(row, np.nan)
    idx = np.flatnonzero(ok)
    pos = np.arange(row.size)
    # For every bin, the nearest populated one; on a tie, the one nearer the middle.
    right = np.clip(np.searchsorted(idx, pos), 0, idx.size - 1)
    left = np.clip(right - 1, 0, idx.size - 1)
    dl, dr = np.abs(pos - idx[left]), np.abs(idx[right] - pos)
    mid = (row.size - 1) / 2.0
    tie_left = np.abs(idx[left] - mid) <= np.abs(idx[right] - mid)
    choose = np.where((dl < dr) | ((dl == dr) & tie_left), idx[left], idx[right])
    return row[choose]


# -- locally weighted regression -----------------------------------------------------------


class LocallyWeightedRegression:
    """C = sum_i d_i C_i / sum_i d_i, d_i = exp(-sqrt((S - S_i)^T Sigma^-1 (S - S_i))) (eqs. 4.9, 4.10).

    Sigma is the covariance of the (non-key) state components over the whole demonstration
    set. With ``key_column`` set, that column is a discrete key in 0..n_keys-1 (the walk
    phase t) and only the demonstrations with the same key take part (the thesis's S_i(t),
    C_i(t)); a key nobody demonstrated (fewer than ``min_points``) gives no opinion.

    The points are whitened once with the Cholesky factor of Sigma (Sigma = L L^T, w = L^-1 s)
    so a query is a Euclidean distance over contiguous rows: about 500 rows per phase for
    25,000 points over 52 phases. The kernel is evaluated as exp(-(r - r_min)): eq. 4.10 is a
    ratio, so the shift changes nothing but keeps far-away queries from underflowing to 0/0.

    Args (beyond the arrays): ``bandwidth`` divides the distance (1.0 is the thesis's kernel);
    ``max_distance`` (Mahalanobis, in bandwidths) gives no opinion when even the nearest
    demonstration is farther (inf, the default, never refuses).
    """

    kind = "locally_weighted_regression"

    def __init__(self, *, states: np.ndarray, corrections: np.ndarray, state_names: Sequence[str],
                 action_names: Sequence[str], covariance: np.ndarray, key_column: int | None = None,
                 n_keys: int | None = None, bandwidth: float = 1.0, max_distance: float = math.inf,
                 min_points: int = 1) -> None:
        s = _as_2d(states, "states")
        c = _as_2d(corrections, "corrections")
        if s.shape[0] != c.shape[0] or s.shape[0] == 0:
            raise ValueError(f"states ({s.shape[0]}) and corrections ({c.shape[0]}) must be equal and non-empty")
        self.state_names = _names(state_names, s.shape[1], "state_names")
        self.action_names = _names(action_names, c.shape[1], "action_names")
        self.key_column = None if key_column is None else int(key_column)
        cols = [i for i in range(s.shape[1]) if i != self.key_column]
        if not cols:
            raise ValueError("LWR needs at least one non-key state column")
        cov = np.asarray(covariance, dtype=float)
        if cov.shape != (len(cols), len(cols)):
            raise ValueError(f"covariance must be {(len(cols), len(cols))}, got {cov.shape}")
        if not float(bandwidth) > 0:
            raise ValueError(f"bandwidth must be > 0, got {bandwidth}")
        self.states, self.corrections, self.covariance = s, c, cov
        self.bandwidth = float(bandwidth)
        self.max_distance = float(max_distance)
        self.min_points = max(1, int(min_points))
        self.provenance: dict[str, Any] = {}
        self._cols = np.array(cols)
        chol = np.linalg.cholesky(cov)
        # Whitening W = L^-1, scaled by 1/bandwidth so a query needs one matvec and a norm.
        self._whiten = np.linalg.inv(chol) / self.bandwidth
        white = s[:, self._cols] @ self._whiten.T
        if self.key_column is None:
            self.n_keys = 1
            order = np.arange(s.shape[0])
            self._offsets = [0, s.shape[0]]
        else:
            keys = np.rint(s[:, self.key_column]).astype(np.int64)
            self.n_keys = int(n_keys) if n_keys is not None else int(keys.max()) + 1
            if keys.min() < 0 or keys.max() >= self.n_keys:
                raise ValueError(f"key column values must be in 0..{self.n_keys - 1}")
            order = np.argsort(keys, kind="stable")
            self._offsets = np.searchsorted(keys[order], np.arange(self.n_keys + 1)).tolist()
        self._white = np.ascontiguousarray(white[order])
        self._corr = np.ascontiguousarray(c[order])
        # Per-key views, made once: slicing in the query would allocate two views per tick.
        self._parts = [(self._white[a:b], self._corr[a:b]) for a, b in zip(self._offsets[:-1], self._offsets[1:])]

    @staticmethod
    def covariance_of(states: np.ndarray, key_column: int | None = None) -> np.ndarray:
        """Sigma of the non-key columns, with a tiny ridge so a flat column cannot make it singular."""
        s = _as_2d(states, "states")
        cols = [i for i in range(s.shape[1]) if i != key_column]
        x = s[:, cols]
        cov = np.atleast_2d(np.cov(x, rowvar=False)) if x.shape[0] > 1 else np.eye(len(cols))
        scale = max(float(np.trace(cov)) / len(cols), 1e-12)
        return cov + np.eye(len(cols)) * scale * 1e-9

    @classmethod
    def fit(cls, states: np.ndarray, corrections: np.ndarray, *, state_names: Sequence[str],
            action_names: Sequence[str], key_column: int | None = None, n_keys: int | None = None,
            bandwidth: float = 1.0, max_distance: float = math.inf,
            min_points: int = 1) -> LocallyWeightedRegression:
        """Build from demonstrations; Sigma is their covariance (:meth:`covariance_of`)."""
        return cls(states=states, corrections=corrections, state_names=state_names, action_names=action_names,
                   covariance=cls.covariance_of(states, key_column), key_column=key_column, n_keys=n_keys,
                   bandwidth=bandwidth, max_distance=max_distance, min_points=min_points)

    def points_for_key(self, key: int) -> int:
        a, b = self._offsets[key], self._offsets[key + 1]
        return b - a

    def correction(self, state: np.ndarray) -> np.ndarray | None:
        s = np.asarray(state, dtype=float)
        if self.key_column is None:
            white, corr = self._parts[0]
        else:
            k = math.floor(float(s[self.key_column]) + 0.5)
            if not 0 <= k < self.n_keys:
                return None
            white, corr = self._parts[k]
            if white.shape[0] < self.min_points:
                return None
        diff = white - self._whiten @ s[self._cols]
        r = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        r_min = r.min()
        if r_min > self.max_distance:
            return None
        d = np.exp(r_min - r)
        return (d @ corr) / d.sum()

    def correction_batch(self, states: np.ndarray) -> np.ndarray:
        """(N, A) corrections; rows with no opinion are NaN (a loop over ``correction``)."""
        s = _as_2d(states, "states")
        out = np.full((s.shape[0], len(self.action_names)), np.nan)
        for i, row in enumerate(s):
            c = self.correction(row)
            if c is not None:
                out[i] = c
        return out

    def to_params(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        params = {"key_column": self.key_column, "n_keys": self.n_keys if self.key_column is not None else None,
                  "bandwidth": self.bandwidth, "max_distance": None if math.isinf(self.max_distance) else self.max_distance,
                  "min_points": self.min_points}
        return params, {"states": self.states, "corrections": self.corrections, "covariance": self.covariance}

    @classmethod
    def from_params(cls, params: dict[str, Any], arrays: dict[str, np.ndarray], *,
                    state_names: tuple[str, ...], action_names: tuple[str, ...]) -> LocallyWeightedRegression:
        md = params.get("max_distance")
        return cls(states=arrays["states"], corrections=arrays["corrections"], covariance=arrays["covariance"],
                   state_names=state_names, action_names=action_names, key_column=params.get("key_column"),
                   n_keys=params.get("n_keys"), bandwidth=params.get("bandwidth", 1.0),
                   max_distance=math.inf if md is None else float(md), min_points=params.get("min_points", 1))


# -- most similar state --------------------------------------------------------------------


def exp_euclidean_similarity(state: np.ndarray, states: np.ndarray, *, scale: float = 1.0) -> np.ndarray:
    """exp(-||s - s_i|| / scale): 1 for the same state, towards 0 far away."""
    diff = states - np.asarray(state, dtype=float)
    return np.exp(-np.sqrt(np.einsum("ij,ij->i", diff, diff)) / float(scale))


# Similarity functions by name; a task domain may instead name its own "module:function".
# Signature: f(state (D,), states (N, D), **params) -> (N,) similarities.
SIMILARITIES: dict[str, str] = {
    "exp_euclidean": "robot_side.mc.generalisers:exp_euclidean_similarity",
}


def resolve_similarity(name: str) -> Callable[..., np.ndarray]:
    """A similarity function from :data:`SIMILARITIES` or a ``"module:function"`` string."""
    spec = SIMILARITIES.get(name, name)
    if ":" not in spec:
        raise ValueError(f"similarity {name!r} is neither one of {sorted(SIMILARITIES)} nor 'module:function'")
    try:
        return resolve(spec, what="similarity")
    except (ImportError, ResolveError) as exc:
        raise ValueError(f"similarity {name!r} cannot be imported ({exc})") from exc


class MostSimilarState:
    """The action of the most similar demonstration if its similarity > ``threshold``, else None.

    ``similarity`` names a function (see :data:`SIMILARITIES`) so a policy file can say which
    one it used; ``similarity_params`` are its keyword arguments. After each query
    ``last_similarity`` and ``last_index`` hold the best match (for
    :class:`~robot_side.mc.reuse.SubstitutionReuse` and for logs).
    """

    kind = "most_similar_state"

    def __init__(self, *, states: np.ndarray, actions: np.ndarray, state_names: Sequence[str],
                 action_names: Sequence[str], threshold: float, similarity: str = "exp_euclidean",
                 similarity_params: dict[str, Any] | None = None) -> None:
        s = _as_2d(states, "states")
        a = _as_2d(actions, "actions")
        if s.shape[0] != a.shape[0] or s.shape[0] == 0:
            raise ValueError(f"states ({s.shape[0]}) and actions ({a.shape[0]}) must be equal and non-empty")
        self.states, self.actions = s, a
        self.state_names = _names(state_names, s.shape[1], "state_names")
        self.action_names = _names(action_names, a.shape[1], "action_names")
        self.threshold = float(threshold)
        self.similarity = str(similarity)
        self.similarity_params = dict(similarity_params or {})
        self._fn = resolve_similarity(self.similarity)
        self.provenance: dict[str, Any] = {}
        self.last_similarity: float | None = None
        self.last_index: int | None = None

    def correction(self, state: np.ndarray) -> np.ndarray | None:
        sims = np.asarray(self._fn(np.asarray(state, dtype=float), self.states, **self.similarity_params), dtype=float)
        i = int(np.argmax(sims))
        self.last_index, self.last_similarity = i, float(sims[i])
        if not self.last_similarity > self.threshold:
            return None
        return self.actions[i].copy()

    def to_params(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        params = {"threshold": self.threshold, "similarity": self.similarity, "similarity_params": self.similarity_params}
        return params, {"states": self.states, "actions": self.actions}

    @classmethod
    def from_params(cls, params: dict[str, Any], arrays: dict[str, np.ndarray], *,
                    state_names: tuple[str, ...], action_names: tuple[str, ...]) -> MostSimilarState:
        return cls(states=arrays["states"], actions=arrays["actions"], state_names=state_names,
                   action_names=action_names, threshold=params["threshold"],
                   similarity=params.get("similarity", "exp_euclidean"),
                   similarity_params=params.get("similarity_params", {}))


# -- hand-tuned linear coupling ------------------------------------------------------------


class LinearCoupling:
    """C = A X + B per output, optionally clipped to +-``limit_abs`` (thesis case (b)).

    ``gain`` A is (n_out, n_in); a single-sensor coupling has one non-zero per row.
    """

    kind = "linear_coupling"

    def __init__(self, *, state_names: Sequence[str], action_names: Sequence[str], gain: np.ndarray,
                 offset: np.ndarray | None = None, limit_abs: float | None = None) -> None:
        a = np.atleast_2d(np.asarray(gain, dtype=float))
        self.gain = a
        self.offset = np.zeros(a.shape[0]) if offset is None else np.asarray(offset, dtype=float).reshape(a.shape[0])
        self.state_names = _names(state_names, a.shape[1], "state_names")
        self.action_names = _names(action_names, a.shape[0], "action_names")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(self.offset))):
            raise ValueError("gain and offset must be finite")
        if limit_abs is not None and not float(limit_abs) > 0:
            raise ValueError(f"limit_abs must be > 0, got {limit_abs}")
        self.limit_abs = None if limit_abs is None else float(limit_abs)
        self.provenance: dict[str, Any] = {}

    def correction(self, state: np.ndarray) -> np.ndarray | None:
        c = self.gain @ np.asarray(state, dtype=float) + self.offset
        if self.limit_abs is not None:
            np.clip(c, -self.limit_abs, self.limit_abs, out=c)
        return c

    def correction_batch(self, states: np.ndarray) -> np.ndarray:
        c = _as_2d(states, "states") @ self.gain.T + self.offset
        return c if self.limit_abs is None else np.clip(c, -self.limit_abs, self.limit_abs)

    def to_params(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return {"limit_abs": self.limit_abs}, {"gain": self.gain, "offset": self.offset}

    @classmethod
    def from_params(cls, params: dict[str, Any], arrays: dict[str, np.ndarray], *,
                    state_names: tuple[str, ...], action_names: tuple[str, ...]) -> LinearCoupling:
        return cls(state_names=state_names, action_names=action_names, gain=arrays["gain"],
                   offset=arrays.get("offset"), limit_abs=params.get("limit_abs"))
