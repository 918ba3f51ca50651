"""``mrmc experiment world --sweep FIELD=V1,V2,...``: the open loop's failure across one world number.

The calibration checks (``tools.experiments.world``) answer "does this world fail like the thesis's
Nao?" for one world. A sweep runs them for each value of one ``UncertaintyConfig`` field (every
other number as given) and puts side by side what changes with it: how many walks fall, which way
(sideways / backwards / forwards), how many of the falls grow gradually, the late sway of every
walk (a walk that rocks to the cap shows there, not in the falls), how many walks end behind their
start, and the mean distance. Reported, no thresholds: it maps where a failure mode lives, e.g.

    mrmc experiment world --uncertainty '{"level": "stance_sag", "stiffness_loss_per_k": 0}' \\
        --sweep roll_compliance_factor=1,3,5,7,9 --seeds 8 --out runs/roll_map

Each value's full checks go to ``--out/<field>=<value>/``; ``--out/sweep.json`` and
``--out/sweep.png`` hold the map.
"""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sim_bridge.walk_uncertainty import UncertaintyConfig, resolve_uncertainty

DIRECTIONS = ("sideways", "backwards", "forwards")


def parse_sweep(text: str) -> tuple[str, list[float]]:
    """``FIELD=V1,V2,...`` -> (field, values); ValueError naming what is wrong."""
    name, sep, values = text.partition("=")
    name = name.strip()
    known = {f.name for f in fields(UncertaintyConfig)} - {"robot_seed"}
    if not sep or not values.strip():
        raise ValueError(f"--sweep {text!r}: expected FIELD=V1,V2,... (e.g. roll_compliance_factor=1,3,5)")
    if name not in known:
        raise ValueError(f"--sweep: unknown world field {name!r}; known: {', '.join(sorted(known))}")
    try:
        numbers = [float(v) for v in values.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"--sweep {text!r}: the values must be numbers") from None
    if len(numbers) < 2 or len(set(numbers)) != len(numbers):
        raise ValueError(f"--sweep {text!r}: give at least two different values")
    return name, numbers


def sweep_worlds(world: UncertaintyConfig, name: str, values: list[float]) -> list[UncertaintyConfig]:
    """The world with ``name`` set to each value, validated before anything runs."""
    return [resolve_uncertainty({**world.to_dict(), name: v, "level": "none"}) for v in values]


def summary_row(name: str, value: float, report: dict[str, Any]) -> dict[str, Any]:
    c = report["checks"]
    return {name: value, "walks": report["walks"], "falls": report["falls"],
            **{d: c["fall_directions"][d] for d in DIRECTIONS},
            "capped": c["capped_runs"]["value"], "gradual_fraction": c["gradual_fraction"]["value"],
            "late_sway_median_rad": c["late_sway"]["median_rad"], "late_sway_max_rad": c["late_sway"]["max_rad"],
            "walked_backwards": c["late_sway"]["walked_backwards"], "distance_mean_m": c["distance_mean_m"]["value"]}


def run_sweep(run_checks: Callable[[UncertaintyConfig, Path], dict[str, Any]], world: UncertaintyConfig,
              name: str, values: list[float], out: Path, rows: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """``run_checks(world, out)`` for each value; the rows, the table and the plot. ``rows`` (if
    given) gets each value's row as soon as it is done: what a Ctrl-C reports."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [] if rows is None else rows
    for value, w in zip(values, sweep_worlds(world, name, values)):
        rows.append(summary_row(name, value, run_checks(w, out / f"{name}={value:g}")))
    result = {"sweep": name, "values": values, "rows": rows, "world": world.to_dict()}
    result["plot"] = str(plot(result, out / "sweep.png"))
    (out / "sweep.json").write_text(json.dumps(result, indent=1))
    return result


# The table's columns: (header, row key, format).
TABLE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("walks", "walks", "5d"), ("falls", "falls", "5d"), ("side", "sideways", "4d"), ("back", "backwards", "4d"),
    ("fwd", "forwards", "3d"), ("capped", "capped", "6d"), ("gradual", "gradual_fraction", "7.2f"),
    ("sway_med", "late_sway_median_rad", "8.3f"), ("sway_max", "late_sway_max_rad", "8.3f"),
    ("behind", "walked_backwards", "6d"), ("mean_m", "distance_mean_m", "6.2f"),
)


def table_text(result: dict[str, Any]) -> str:
    name = result["sweep"]
    header = " ".join(f"{h:>{len(format(0, f))}}" for h, _, f in TABLE_COLUMNS)
    lines = [f"open loop (case a) across {name}: falls by direction, gradual share of falls, late sway "
             "(median per-cycle roll p-p of each walk's last 5 cycles), walks ending behind their start",
             f"  {name:>24} {header}"]
    lines += [f"  {r[name]:>24g} " + " ".join(format(r[key], f) for _, key, f in TABLE_COLUMNS) for r in result["rows"]]
    return "\n".join(lines)


def plot(result: dict[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    name, rows = result["sweep"], result["rows"]
    x = np.arange(len(rows))
    labels = [f"{r[name]:g}" for r in rows]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    ax = axes[0]
    bottom = np.zeros(len(rows))
    for key in (*DIRECTIONS, "capped"):
        v = np.array([r[key] for r in rows], dtype=float)
        ax.bar(x, v, bottom=bottom, label=key if key == "capped" else f"fell {key}")
        bottom += v
    ax.set_ylabel("walks")
    ax.set_title("how each walk ended")
    ax.legend(fontsize=8)
    panels = ((axes[1], "sway late in each walk", "late sway: roll p-p per cycle (rad)",
               (("late_sway_median_rad", "o-", "median over walks"), ("late_sway_max_rad", "s--", "max over walks"))),
              (axes[2], "distance, gradual falls", "",
               (("distance_mean_m", "o-", "mean distance (m)"), ("gradual_fraction", "s--", "gradual share of falls"))))
    for ax, title, ylabel, series in panels:
        for key, style, label in series:
            ax.plot(x, [r[key] for r in rows], style, label=label)
        ax.set_title(title)
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=8)
    axes[2].axhline(0.0, color="grey", lw=0.5)
    for ax in axes:
        ax.set_xticks(x, labels)
        ax.set_xlabel(name)
    fig.suptitle(f"mrmc experiment world --sweep {name}: the open loop across one world number", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
