"""A top-down PNG of the field for experiment figures and debugging (matplotlib, no GUI).

Uses the object-oriented Agg canvas, so it never changes matplotlib's global backend.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle, Wedge

from robot_side.link.field_geometry import FIELD_LENGTH_M, FIELD_WIDTH_M, SLOT_CENTRES_RAD, SLOT_WIDTH_RAD
from robot_side.link.task_wire import MAX_FREE_DISTANCE_M, Perception
from sim_bridge.field.world import (
    BALL_RADIUS_M,
    CARPET_HALF_LENGTH_M,
    CARPET_HALF_WIDTH_M,
    GOAL_AREA_DEPTH_M,
    GOAL_AREA_HALF_WIDTH_M,
    ROBOT_RADIUS_M,
    FieldWorld,
)


def render_field(
    world: FieldWorld,
    path: str | Path,
    *,
    perception: Perception | None = None,
    trail_xy: Sequence[tuple[float, float]] | None = None,
    destination_xy: tuple[float, float] | None = None,
    title: str | None = None,
    dpi: int = 100,
) -> Path:
    """Draw the field, goals, obstacles, ball and robot (true pose filled, believed pose as
    an outline) to ``path``; with ``perception``, its 15 free-space slots around the believed
    pose (goal slots in yellow); ``trail_xy`` is the path so far, ``destination_xy`` a target.

    Returns:
        The written path.
    """
    truth = world.truth()
    fig = Figure(figsize=(7.4, 5.4), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.02, 0.02, 0.96, 0.92 if title else 0.96))
    ax.set_xlim(-CARPET_HALF_LENGTH_M - 0.1, CARPET_HALF_LENGTH_M + 0.1)
    ax.set_ylim(-CARPET_HALF_WIDTH_M - 0.1, CARPET_HALF_WIDTH_M + 0.1)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.add_patch(
        Rectangle(
            (-CARPET_HALF_LENGTH_M, -CARPET_HALF_WIDTH_M),
            2 * CARPET_HALF_LENGTH_M,
            2 * CARPET_HALF_WIDTH_M,
            color="#2e8b3a",
        )
    )
    # Field lines: border, half-way line, centre circle.
    line = {"fill": False, "edgecolor": "white", "linewidth": 1.5}
    ax.add_patch(Rectangle((-FIELD_LENGTH_M / 2, -FIELD_WIDTH_M / 2), FIELD_LENGTH_M, FIELD_WIDTH_M, **line))
    ax.plot([0, 0], [-FIELD_WIDTH_M / 2, FIELD_WIDTH_M / 2], color="white", linewidth=1.5)
    ax.add_patch(Circle((0, 0), 0.6, **line))
    for s in (1.0, -1.0):  # the penalty areas
        x0 = s * FIELD_LENGTH_M / 2 - (GOAL_AREA_DEPTH_M if s > 0 else 0.0)
        ax.add_patch(Rectangle((x0, -GOAL_AREA_HALF_WIDTH_M), GOAL_AREA_DEPTH_M, 2 * GOAL_AREA_HALF_WIDTH_M, **line))
    for b in world.static_boxes:
        colour = "gold" if b.kind.startswith("goal") else "lightgrey"
        ax.add_patch(Rectangle((b.cx - b.hx, b.cy - b.hy), 2 * b.hx, 2 * b.hy, color=colour))
    for o in truth.obstacles:
        ax.add_patch(
            Rectangle((o.x_m - o.size_x_m / 2, o.y_m - o.size_y_m / 2), o.size_x_m, o.size_y_m, color="#d0d0d0", ec="black")
        )
    if perception is not None:
        bp = perception.believed_pose
        fs = perception.free_space
        for i, c in enumerate(SLOT_CENTRES_RAD):
            a = math.degrees(bp.theta_rad + c)
            w = math.degrees(SLOT_WIDTH_RAD / 2)
            # Noise moves a free slot's reading below the maximum: call it free above 80 %.
            free = fs.distances_m[i] >= 0.8 * MAX_FREE_DISTANCE_M
            colour = "yellow" if fs.goal_flags[i] else ("#9fe89f" if free else "#ff7f7f")
            ax.add_patch(
                Wedge((bp.x_m, bp.y_m), float(fs.distances_m[i]), a - w, a + w, color=colour, alpha=0.35, lw=0)
            )
    if trail_xy:
        xs, ys = zip(*trail_xy, strict=True)
        ax.plot(xs, ys, color="blue", linewidth=1.2)
    if destination_xy is not None:
        ax.plot([destination_xy[0]], [destination_xy[1]], marker="x", color="red", markersize=10, mew=2)
    ax.add_patch(Circle(truth.ball_xy_m, max(BALL_RADIUS_M, 0.05), color="orange", ec="black", zorder=5))
    rp = truth.robot_pose
    ax.add_patch(Circle((rp.x_m, rp.y_m), ROBOT_RADIUS_M, color="#3050ff", zorder=6))
    ax.plot(
        [rp.x_m, rp.x_m + 0.3 * math.cos(rp.theta_rad)], [rp.y_m, rp.y_m + 0.3 * math.sin(rp.theta_rad)], color="black", zorder=7
    )
    bp = world.believed_pose
    ax.add_patch(Circle((bp.x_m, bp.y_m), ROBOT_RADIUS_M, fill=False, ec="cyan", ls="--", zorder=7))
    if title:
        fig.suptitle(title)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return out
