"""Drawing the teacher console (thesis fig. 6.7) onto a pygame Surface; no events, no I/O.

Left: the field with the robot's believed pose, its free-space slots at the current
resolution (low/medium: green free, red occupied out to the 120 cm threshold; high and the
dribble task: each slot as far as its distance, coloured from red near to green far, goal
slots edged in yellow), the current destination and the path so far. Right: the decision,
its resolution and action, the Elaborate button (obstacle) or Shoot/Dribble buttons (dribble),
and the nine radio buttons on an arc at the bottom right.

:class:`ConsoleLayout` holds every rectangle and the field <-> pixel mapping, so the app's
hit-testing and this drawing agree by construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from robot_side.link import task_wire as tw
from robot_side.link.field_geometry import (
    FIELD_LENGTH_M,
    FIELD_WIDTH_M,
    GOAL_WIDTH_M,
    OPPONENT_GOAL_X_M,
    OWN_GOAL_X_M,
)
from robot_side.link.task_wire import MAX_FREE_DISTANCE_M
from teleop.console.widgets import Button, RadioArc, Rect

# The carpet around the lines (SPL: the field plus a border), for clicks near the lines.
BORDER_M = 0.7
GOAL_DEPTH_M = 0.4
CENTRE_CIRCLE_RADIUS_M = 0.6
PENALTY_DEPTH_M = 0.6
PENALTY_WIDTH_M = 2.2
# Low/medium slots are drawn out to the occupancy threshold (thesis 6.1.1).
OCCUPANCY_THRESHOLD_M = 1.2

BG = (28, 30, 36)
CARPET = (24, 100, 44)
LINE = (235, 235, 235)
TEXT = (230, 230, 230)
DIM = (120, 120, 128)
FREE = (110, 235, 90)
OCCUPIED = (220, 40, 40)
GOAL_EDGE = (250, 220, 40)
OPP_GOAL = (245, 215, 40)
OWN_GOAL = (60, 110, 230)
ROBOT = (250, 250, 250)
DEST = (255, 90, 220)
PATH = (120, 220, 255)
BALL = (255, 140, 0)
BUTTON = (70, 90, 140)
BUTTON_OFF = (60, 60, 66)
ACCENT = (255, 200, 60)


@dataclass(frozen=True)
class ConsoleLayout:
    """Where everything is on a ``size`` window."""

    size: tuple[int, int] = (1100, 600)
    px_per_m: float = 100.0
    field_origin_px: tuple[int, int] = (20, 30)

    @property
    def field_rect(self) -> Rect:
        w = int(round((FIELD_LENGTH_M + 2 * BORDER_M) * self.px_per_m))
        h = int(round((FIELD_WIDTH_M + 2 * BORDER_M) * self.px_per_m))
        return Rect(self.field_origin_px[0], self.field_origin_px[1], w, h)

    @property
    def panel_x(self) -> int:
        fr = self.field_rect
        return fr.x + fr.w + 24

    def field_to_px(self, x_m: float, y_m: float) -> tuple[int, int]:
        fr = self.field_rect
        cx, cy = fr.x + fr.w / 2, fr.y + fr.h / 2
        return (int(round(cx + x_m * self.px_per_m)), int(round(cy - y_m * self.px_per_m)))

    def px_to_field(self, px: float, py: float) -> tuple[float, float]:
        fr = self.field_rect
        cx, cy = fr.x + fr.w / 2, fr.y + fr.h / 2
        return ((px - cx) / self.px_per_m, (cy - py) / self.px_per_m)

    @property
    def elaborate_rect(self) -> Rect:
        return Rect(self.panel_x, 250, 150, 40)

    @property
    def shoot_rect(self) -> Rect:
        return Rect(self.panel_x, 250, 120, 40)

    @property
    def dribble_rect(self) -> Rect:
        return Rect(self.panel_x + 135, 250, 120, 40)

    @property
    def radio_centre(self) -> tuple[int, int]:
        return (self.panel_x + 125, self.size[1] - 60)

    def make_radio_arc(self, task: str) -> RadioArc:
        n = tw.radio_count(task)
        return RadioArc(self.radio_centre, 110, n=n, button_radius=11 if n <= 9 else 9,
                        bearings_rad=tuple(tw.radio_button_bearing_rad(i, task) for i in range(n)))


@dataclass
class ViewModel:
    """What the console shows this frame (the app fills it in)."""

    task: str
    decision: tw.DecisionState | None = None
    trail_xy_m: list[tuple[float, float]] = field(default_factory=list)
    link_text: str = "no robot state yet"
    last_sent: str = ""
    # The dribble task's chosen direction button (None: leave it to the model).
    selected_radio: int | None = None


def _wedge(layout: ConsoleLayout, x: float, y: float, a0: float, a1: float, r_m: float,
           steps: int = 8) -> list[tuple[int, int]]:
    pts = [layout.field_to_px(x, y)]
    for k in range(steps + 1):
        a = a0 + (a1 - a0) * k / steps
        pts.append(layout.field_to_px(x + r_m * math.cos(a), y + r_m * math.sin(a)))
    return pts


def _distance_colour(d_m: float) -> tuple[int, int, int]:
    f = max(0.0, min(1.0, d_m / MAX_FREE_DISTANCE_M))
    return (int(OCCUPIED[0] * (1 - f) + FREE[0] * f), int(OCCUPIED[1] * (1 - f) + FREE[1] * f),
            int(OCCUPIED[2] * (1 - f) + FREE[2] * f))


def _draw_field(pg: Any, s: Any, L: ConsoleLayout) -> None:
    fr = L.field_rect
    pg.draw.rect(s, CARPET, fr.as_tuple())
    hx, hy = FIELD_LENGTH_M / 2, FIELD_WIDTH_M / 2
    tl, br = L.field_to_px(-hx, hy), L.field_to_px(hx, -hy)
    pg.draw.rect(s, LINE, (tl[0], tl[1], br[0] - tl[0], br[1] - tl[1]), 2)
    pg.draw.line(s, LINE, L.field_to_px(0, hy), L.field_to_px(0, -hy), 2)
    pg.draw.circle(s, LINE, L.field_to_px(0, 0), int(CENTRE_CIRCLE_RADIUS_M * L.px_per_m), 2)
    for sign in (-1, 1):
        x_line = sign * hx
        x_in = sign * (hx - PENALTY_DEPTH_M)
        p = [L.field_to_px(x_line, PENALTY_WIDTH_M / 2), L.field_to_px(x_in, PENALTY_WIDTH_M / 2),
             L.field_to_px(x_in, -PENALTY_WIDTH_M / 2), L.field_to_px(x_line, -PENALTY_WIDTH_M / 2)]
        pg.draw.lines(s, LINE, False, p, 2)
    for x_goal, colour, sign in ((OPPONENT_GOAL_X_M, OPP_GOAL, 1), (OWN_GOAL_X_M, OWN_GOAL, -1)):
        a = L.field_to_px(x_goal, GOAL_WIDTH_M / 2)
        b = L.field_to_px(x_goal + sign * GOAL_DEPTH_M, -GOAL_WIDTH_M / 2)
        pg.draw.rect(s, colour, (min(a[0], b[0]), a[1], abs(b[0] - a[0]), b[1] - a[1]))


def _draw_slots(pg: Any, s: Any, L: ConsoleLayout, d: tw.DecisionState) -> None:
    pose = d.perception.believed_pose
    fs = d.perception.free_space
    overlay = pg.Surface(s.get_size(), pg.SRCALPHA)
    # Long slots must not spill over the panel.
    overlay.set_clip(L.field_rect.as_tuple())
    occ = tw.occupancy(d)
    if occ is not None:
        centres, half = tw.slot_centres_rad(d.resolution), tw.slot_width_rad(d.resolution) / 2
        for c, o in zip(centres, occ):
            a = pose.theta_rad + c
            pts = _wedge(L, pose.x_m, pose.y_m, a - half, a + half, OCCUPANCY_THRESHOLD_M)
            pg.draw.polygon(overlay, (*(OCCUPIED if o else FREE), 170), pts)
            pg.draw.polygon(overlay, (0, 0, 0, 200), pts, 1)
    else:
        centres, half = tw.slot_centres_rad(tw.HIGH), tw.slot_width_rad(tw.HIGH) / 2
        for c, dist, goal in zip(centres, fs.distances_m, fs.goal_flags):
            a = pose.theta_rad + c
            pts = _wedge(L, pose.x_m, pose.y_m, a - half, a + half, float(dist), steps=4)
            pg.draw.polygon(overlay, (*_distance_colour(float(dist)), 140), pts)
            pg.draw.polygon(overlay, (*GOAL_EDGE, 255) if goal else (0, 0, 0, 160), pts, 2 if goal else 1)
    s.blit(overlay, (0, 0))


def _draw_robot(pg: Any, s: Any, L: ConsoleLayout, vm: ViewModel, d: tw.DecisionState) -> None:
    pose = d.perception.believed_pose
    s.set_clip(L.field_rect.as_tuple())
    if len(vm.trail_xy_m) >= 2:
        pg.draw.lines(s, PATH, False, [L.field_to_px(x, y) for x, y in vm.trail_xy_m], 2)
    here = L.field_to_px(pose.x_m, pose.y_m)
    if d.destination_xy_m is not None:
        dest = L.field_to_px(*d.destination_xy_m)
        pg.draw.line(s, DEST, here, dest, 2)
        pg.draw.line(s, DEST, (dest[0] - 8, dest[1] - 8), (dest[0] + 8, dest[1] + 8), 3)
        pg.draw.line(s, DEST, (dest[0] - 8, dest[1] + 8), (dest[0] + 8, dest[1] - 8), 3)
    if d.perception.ball_relative is not None:
        dist, bearing = d.perception.ball_relative
        a = pose.theta_rad + bearing
        pg.draw.circle(s, BALL, L.field_to_px(pose.x_m + dist * math.cos(a), pose.y_m + dist * math.sin(a)), 6)
    pg.draw.circle(s, ROBOT, here, 10)
    nose = L.field_to_px(pose.x_m + 0.25 * math.cos(pose.theta_rad), pose.y_m + 0.25 * math.sin(pose.theta_rad))
    pg.draw.line(s, (20, 20, 20), here, nose, 3)
    s.set_clip(None)


def _text(s: Any, font: Any, text: str, pos: tuple[int, int], colour=TEXT) -> None:
    s.blit(font.render(text, True, colour), pos)


def _draw_button(pg: Any, s: Any, font: Any, b: Button, *, active: bool = False) -> None:
    if not b.visible:
        return
    colour = (BUTTON if b.enabled else BUTTON_OFF) if not active else (150, 110, 40)
    pg.draw.rect(s, colour, b.rect.as_tuple(), border_radius=6)
    pg.draw.rect(s, TEXT if b.enabled else DIM, b.rect.as_tuple(), 2, border_radius=6)
    img = font.render(b.label, True, TEXT if b.enabled else DIM)
    cx, cy = b.rect.centre
    s.blit(img, (cx - img.get_width() // 2, cy - img.get_height() // 2))


def _draw_panel(pg: Any, s: Any, L: ConsoleLayout, vm: ViewModel, fonts: dict[str, Any],
                buttons: dict[str, Button], radio: RadioArc) -> None:
    x = L.panel_x
    big, font, small = fonts["big"], fonts["normal"], fonts["small"]
    title = "Obstacle avoidance (MRM+C)" if vm.task == tw.TASK_OBSTACLE else "Ball dribbling (M+C)"
    _text(s, big, title, (x, 30))
    d = vm.decision
    if vm.task == tw.TASK_OBSTACLE:
        _text(s, font, "Detail resolution:", (x, 70))
        for i, name in enumerate(tw.RESOLUTION_NAMES):
            r = Rect(x + i * 88, 92, 80, 28)
            on = d is not None and d.resolution == i
            pg.draw.rect(s, ACCENT if on else BUTTON_OFF, r.as_tuple(), border_radius=4)
            img = font.render(name.capitalize(), True, (20, 20, 20) if on else DIM)
            s.blit(img, (r.centre[0] - img.get_width() // 2, r.centre[1] - img.get_height() // 2))
    if d is None:
        _text(s, font, "waiting for the robot's decision...", (x, 140), DIM)
    else:
        pose = d.perception.believed_pose
        _text(s, font, f"Decision #{d.decision_seq}   episode {d.episode}", (x, 132))
        _text(s, small, f"believed pose ({pose.x_m:+.2f}, {pose.y_m:+.2f}) m, "
                        f"{math.degrees(pose.theta_rad):+.0f} deg", (x, 156))
        _text(s, font, f"Action: {action_text(d, radio)}", (x, 178))
        src = d.source + ("" if d.similarity is None else f" (similarity {d.similarity:.2f})")
        _text(s, small, f"source: {src}" + (f"   skill: {tw.SKILLS[d.skill]}" if vm.task == tw.TASK_DRIBBLE
                                            and 0 <= d.skill < len(tw.SKILLS) else ""), (x, 202))
        if d.task == tw.TASK_OBSTACLE and d.resolution == tw.HIGH:
            _text(s, small, "click on the field to give the destination point", (x, 222), ACCENT)
    for b in buttons.values():
        _draw_button(pg, s, font, b)
    _text(s, small, vm.link_text, (x, 300), DIM)
    if vm.last_sent:
        _text(s, small, f"sent: {vm.last_sent}", (x, 318), ACCENT)
    # The radio arc (bottom right of fig. 6.7).
    label = "Dribble direction" if vm.task == tw.TASK_DRIBBLE else "Direction"
    _text(s, font, label, (radio.centre[0] - 60, radio.centre[1] - radio.arc_radius - 46))
    pg.draw.circle(s, ROBOT, radio.centre, 9)
    chosen = robot_direction(d, radio)
    picked = vm.selected_radio if vm.task == tw.TASK_DRIBBLE else None
    if picked is not None and picked != chosen:
        _text(s, small, f"your pick: direction {picked + 1} (ringed)", (radio.centre[0] - 60,
                                                                    radio.centre[1] - radio.arc_radius - 26), ACCENT)
    for b in radio.buttons:
        on = b.index in radio.enabled
        pg.draw.line(s, (70, 70, 78), radio.centre, b.centre, 1)
        pg.draw.circle(s, (40, 40, 46), b.centre, b.radius)
        pg.draw.circle(s, TEXT if on else (80, 80, 86), b.centre, b.radius, 2)
        if chosen == b.index:
            pg.draw.circle(s, ACCENT, b.centre, b.radius - 5)
        if picked == b.index:
            pg.draw.circle(s, ACCENT, b.centre, b.radius + 3, 2)
        img = small.render(str(b.index + 1), True, TEXT if on else (80, 80, 86))
        dx = b.centre[0] - radio.centre[0]
        dy = b.centre[1] - radio.centre[1]
        n = math.hypot(dx, dy) or 1.0
        s.blit(img, (b.centre[0] + int(dx / n * 22) - img.get_width() // 2,
                     b.centre[1] + int(dy / n * 22) - img.get_height() // 2))


def robot_direction(d: tw.DecisionState | None, radio: RadioArc) -> int | None:
    """The radio button (0-based) of the robot's chosen direction: the one the arc highlights
    and the action text names, so the two always agree (None: no direction to show)."""
    if d is None:
        return None
    if d.task == tw.TASK_OBSTACLE:
        if d.action_code == tw.ACTION_POINT or d.action_code >= tw.RESOLUTION_SLOTS[d.resolution]:
            return None
        return tw.slot_to_radio(d.resolution, d.action_code)
    if d.action_code == tw.ACTION_DRIBBLE and d.direction_rad is not None:
        gaps = [abs(b - d.direction_rad) for b in radio.bearings_rad]
        return gaps.index(min(gaps))
    return None


def action_text(d: tw.DecisionState, radio: RadioArc) -> str:
    """The robot's action in words, naming the direction button the arc highlights (1-based, as drawn)."""
    direction = robot_direction(d, radio)
    named = "" if direction is None else f"direction {direction + 1}"
    if d.task == tw.TASK_DRIBBLE:
        kick = {tw.ACTION_SHOOT: "shoot", tw.ACTION_DRIBBLE: "dribble"}.get(d.action_code, "none yet")
        if d.action_code == tw.ACTION_DRIBBLE and d.direction_rad is not None:
            kick += f", {named} ({math.degrees(d.direction_rad):+.0f} deg)"
        return kick
    if d.action_code == tw.ACTION_POINT:
        dest = d.destination_xy_m
        return "go to a point" if dest is None else f"go to ({dest[0]:+.2f}, {dest[1]:+.2f})"
    if direction is None:
        return f"slot {d.action_code}"
    return named + ("" if d.direction_rad is None else f" ({math.degrees(d.direction_rad):+.0f} deg)")


def draw_console(pg: Any, surface: Any, layout: ConsoleLayout, vm: ViewModel, fonts: dict[str, Any],
                 buttons: dict[str, Button], radio: RadioArc) -> None:
    """Draw one frame: the field view, then the panel with its buttons and the radio arc."""
    surface.fill(BG)
    _draw_field(pg, surface, layout)
    d = vm.decision
    if d is not None:
        _draw_slots(pg, surface, layout, d)
        _draw_robot(pg, surface, layout, vm, d)
    _draw_panel(pg, surface, layout, vm, fonts, buttons, radio)


def make_fonts(pg: Any) -> dict[str, Any]:
    pg.font.init()
    return {"big": pg.font.Font(None, 30), "normal": pg.font.Font(None, 24), "small": pg.font.Font(None, 19)}


def trail_point(trail: list[tuple[float, float]], x_m: float, y_m: float, *, min_step_m: float = 0.02,
                max_points: int = 2000) -> None:
    """Append a believed position to the path so far, skipping jitter below ``min_step_m``."""
    if trail and math.hypot(trail[-1][0] - x_m, trail[-1][1] - y_m) < min_step_m:
        return
    trail.append((float(x_m), float(y_m)))
    if len(trail) > max_points:
        del trail[: len(trail) - max_points]


__all__ = ["ConsoleLayout", "ViewModel", "draw_console", "make_fonts", "trail_point"]
