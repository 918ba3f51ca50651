"""The one percentile summary every report uses."""

import math

from robot_side.common.stats import percentiles


def test_percentiles_ignore_non_finite_and_report_none_when_empty():
    s = percentiles([1.0, 2.0, 3.0, math.nan, 100.0])
    assert s["max"] == 100.0 and s["p50"] == 2.5 and 3.0 < s["p99"] < 100.0
    assert percentiles([]) == {"p50": None, "p99": None, "max": None}
    assert percentiles([math.inf, math.nan])["p50"] is None
