"""The statistics every experiment reports, through scipy: one-sided tests, paired differences, intervals.

One home, so that the walk, teacher, obstacle and dribbling experiments test the same way and
say "significant" by the same rule (``p < ALPHA``, or an interval that excludes zero). A test
that cannot be computed (too few values, all differences zero) returns NaN and "not
significant", never an exception.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import stats

ALPHA = 0.05
# The two-sided 95 % normal quantile (1.95996...).
Z_95 = float(stats.norm.ppf(0.975))


def _verdict(p: float, alpha: float) -> bool:
    return bool(p < alpha) if not math.isnan(p) else False


def mann_whitney_greater(x: Sequence[float], y: Sequence[float], *, alpha: float = ALPHA) -> dict[str, Any]:
    """One-sided Mann-Whitney U, H1: ``x`` tends to be larger than ``y`` (independent samples)."""
    u = p = float("nan")
    if len(x) >= 1 and len(y) >= 1:
        try:
            res = stats.mannwhitneyu(x, y, alternative="greater")
            u, p = float(res.statistic), float(res.pvalue)
        except ValueError:
            pass
    return {"u": u, "p": p, "significant": _verdict(p, alpha), "alternative": "greater", "n": [len(x), len(y)]}


def wilcoxon_greater(differences: Sequence[float], *, alpha: float = ALPHA) -> dict[str, Any]:
    """One-sided Wilcoxon signed-rank on paired differences, H1: they tend to be positive."""
    d = np.asarray(differences, dtype=float)
    w = p = float("nan")
    if len(d) > 1 and np.any(d != 0.0):
        try:
            res = stats.wilcoxon(d, alternative="greater")
            w, p = float(res.statistic), float(res.pvalue)
        except ValueError:
            pass
    return {"w": w, "p": p, "significant": _verdict(p, alpha), "alternative": "greater", "n_pairs": len(d)}


def welch_greater(x: Sequence[float], y: Sequence[float], *, alpha: float = ALPHA) -> dict[str, Any]:
    """One-sided Welch t test, H1: the mean of ``x`` is larger than that of ``y``."""
    t = p = float("nan")
    if len(x) >= 2 and len(y) >= 2:
        res = stats.ttest_ind(x, y, equal_var=False, alternative="greater")
        t, p = float(res.statistic), float(res.pvalue)
    return {"t": t, "p": p, "significant": _verdict(p, alpha)}


def fisher_two_sided(successes_a: int, trials_a: int, successes_b: int, trials_b: int, *,
                     alpha: float = ALPHA) -> dict[str, Any]:
    """Fisher's exact test on two success rates (two-sided)."""
    table = [[successes_a, trials_a - successes_a], [successes_b, trials_b - successes_b]]
    p = float(stats.fisher_exact(table, alternative="two-sided").pvalue)
    return {"p": p, "significant": _verdict(p, alpha)}


def paired_mean_difference(differences: Sequence[float]) -> dict[str, Any]:
    """Mean of paired differences, its standard error and a normal 95 % interval.

    ``significant``: the interval excludes zero (needs two or more pairs).
    """
    d = np.asarray(differences, dtype=float)
    n = len(d)
    mean = float(d.mean()) if n else float("nan")
    se = float(stats.sem(d)) if n > 1 else float("nan")
    lo, hi = mean - Z_95 * se, mean + Z_95 * se
    return {"mean": mean, "se": se, "ci95": [lo, hi], "n": n,
            "significant": bool(n > 1 and (lo > 0 or hi < 0))}


def wilson_interval(successes: int, trials: int) -> list[float]:
    """95 % Wilson score interval of a success rate ([NaN, NaN] for no trials)."""
    if trials == 0:
        return [float("nan"), float("nan")]
    ci = stats.binomtest(int(successes), int(trials)).proportion_ci(confidence_level=0.95, method="wilson")
    return [float(ci.low), float(ci.high)]


def paired_greater(x_by_key: dict[Any, float], y_by_key: dict[Any, float], *,
                   alpha: float = ALPHA) -> dict[str, Any]:
    """Paired one-sided comparison, H1: x is larger than y on the same key (seed, or robot and seed).

    The one-sided Wilcoxon signed-rank test on the differences of the keys both hold, with the
    mean difference and its normal 95 % interval (NaN and "not significant" with fewer than two pairs).
    """
    d = [x - y_by_key[k] for k, x in x_by_key.items() if k in y_by_key]
    mean = paired_mean_difference(d)
    return {**wilcoxon_greater(d, alpha=alpha), "mean_difference_m": mean["mean"], "se_m": mean["se"],
            "ci95_m": mean["ci95"], "wins": int(sum(v > 0 for v in d)), "losses": int(sum(v < 0 for v in d))}
