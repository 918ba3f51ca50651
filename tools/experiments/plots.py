"""The walk experiment's figures: fig. 4.17's horizontal box plot, per robot and pooled."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

CASE_LABELS: dict[str, str] = {
    "a": "(a) OL",
    "b": "(b) OL+JS+SS+HT+FC",
    "c": "(c) OL+JS+SS+NF+FC",
    "d": "(d) OL+AO",
    "e": "(e) OL+AO+TS+MS+LWR+AC",
    "f": "(f) (e) + delay pairing",
}
CASES: tuple[str, ...] = tuple(CASE_LABELS)


def box_plot_rows(cases: dict[str, dict[str, Any]]) -> list[str]:
    """The cases fig. 4.17's box plot draws, bottom to top: only those that ran ((a) on top, as in the thesis)."""
    return [c for c in reversed(CASES) if cases[c].get("ran", True)]


def box_plot(cases: dict[str, dict[str, Any]], path: Path, *, title: str) -> Path:
    """Horizontal boxes per case, like fig. 4.17: mean line, whiskers to min and max, IQR boxes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    order = box_plot_rows(cases)
    data = [np.asarray(cases[c]["distances_m"], dtype=float) * 100.0 for c in order]
    fig, ax = plt.subplots(figsize=(10, 1.6 + 0.6 * len(order)))
    ax.boxplot(data, orientation="horizontal", whis=(0, 100), showmeans=True, meanline=True,
               medianprops={"linestyle": ":", "color": "grey"},
               meanprops={"linestyle": "-", "color": "black", "linewidth": 2})
    ax.set_yticks(range(1, len(order) + 1), [CASE_LABELS[c] for c in order])
    ax.set_xlabel("distance traveled before falling (cm)   [thick: mean, dotted: median, whiskers: min-max]")
    ax.set_title(title, fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
