"""The teacher console app (thesis 6.1.4, fig. 6.7): robot state in, teacher commands out.

It subscribes to ``Keys(...).state``, decodes each decision broadcast
(:mod:`robot_side.link.task_wire`), draws at ~30 Hz and, on a click, publishes a
:class:`~robot_side.link.wire.TeacherCommand` on ``Keys(...).command`` naming the decision shown.
Clicks: Elaborate (obstacle, low/medium); a radio button (obstacle: a correct command with
that direction, five enabled at low, nine at medium, none at high; dribble: choose the
dribble direction); the field (obstacle, high only: the destination point); Shoot / Dribble
(dribble). Keys: E elaborate, 1-9 radio buttons, S shoot, D dribble, SPACE emergency STOP
(on `<prefix>/<robot>/safety/stop`, whatever the decision state), Esc quit.

A team of robots through one router: the console follows the one robot its ``keys`` name
(``mrmc console --robot nao2``), shows that name, and lists the other robots whose state it
hears on ``<prefix>/*/state``, so a teacher who typed another name sees which are there.

Headless with ``SDL_VIDEODRIVER=dummy`` (tests post pygame events or call
:meth:`ConsoleApp.handle_event`); :meth:`ConsoleApp.save_screenshot` writes a PNG.
"""

from __future__ import annotations

import logging
import os
import random
import time
from dataclasses import dataclass, field
from typing import Any

from robot_side.link import task_wire as tw
from robot_side.link import wire
from robot_side.link.transport import Keys
from teleop.console.view import (
    ConsoleLayout,
    ViewModel,
    draw_console,
    make_fonts,
    trail_point,
)
from teleop.console.widgets import Button, ClickTracker
from teleop.devices import pygame_host
from teleop.publisher import why_nothing_applies
from teleop.stop_sender import StopSender

log = logging.getLogger(__name__)

FRAME_RATE_HZ = 30.0
# Past this without a broadcast the console says the robot is silent (clicks still name the
# last decision; the robot refuses them as stale if it has moved on).
LINK_STALE_S = 2.0


@dataclass
class ConsoleCounters:
    frames: int = 0
    states_received: int = 0
    states_rejected: dict[str, int] = field(default_factory=dict)
    commands_sent: int = 0
    clicks_ignored: int = 0
    stops_sent: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {"frames": self.frames, "states_received": self.states_received,
                "states_rejected": dict(self.states_rejected), "commands_sent": self.commands_sent,
                "clicks_ignored": self.clicks_ignored, "stops_sent": self.stops_sent}


class ConsoleApp:
    """The console; a context manager (pygame and the Zenoh entities are released in ``close``).

    Args:
        task: ``"obstacle"`` or ``"dribble"``.
        session: an open Zenoh session (the caller owns it), or None for an offline view fed
            with :meth:`set_decision`.
        keys: the key expressions.
        size: window size in pixels.
        sender_id: u32 id stamped on commands (default random per console).
    """

    def __init__(self, *, task: str, session: Any | None = None, keys: Keys | None = None,
                 size: tuple[int, int] = (1100, 600), sender_id: int | None = None) -> None:
        if task not in tw.TASKS:
            raise ValueError(f"task {task!r}; allowed: {list(tw.TASKS)}")
        self.task = task
        self.keys = keys or Keys()
        self.sender_id = random.getrandbits(32) if sender_id is None else int(sender_id)
        self.counters = ConsoleCounters()
        self.layout = ConsoleLayout(size=size)
        self.vm = ViewModel(task=task)
        self.sent: list[wire.TeacherCommand] = []
        self.running = True
        self._cmd_seq = 0
        self._last_state_t: float | None = None
        # The newest state's own reason why nothing applies ('' for none).
        self._robot_says = ""
        self._clicks = ClickTracker()
        L = self.layout
        self.buttons: dict[str, Button] = {
            "elaborate": Button("elaborate", "Elaborate", L.elaborate_rect, visible=task == tw.TASK_OBSTACLE),
            "shoot": Button("shoot", "Shoot", L.shoot_rect, visible=task == tw.TASK_DRIBBLE),
            "dribble": Button("dribble", "Dribble", L.dribble_rect, visible=task == tw.TASK_DRIBBLE),
        }
        self.radio = L.make_radio_arc(task)
        self._sub = self._pub = self._roll = None
        # The robots whose state broadcasts this console hears (a team through one router).
        self.robots_heard: set[str] = set()
        self._stopper: StopSender | None = None
        self._pg = pygame_host.acquire()
        pg = self._pg
        try:
            self.surface = pg.display.get_surface()
            if self.surface is None or self.surface.get_size() != size:
                self.surface = pg.display.set_mode(size)
            pg.display.set_caption(f"mrmc teacher console ({task}, robot {self.keys.robot})")
            self.fonts = make_fonts(pg)
            self._inbox = pygame_host.subscribe((pg.MOUSEBUTTONDOWN, pg.MOUSEBUTTONUP, pg.KEYDOWN, pg.QUIT))
            if session is not None:
                import zenoh

                self._sub = session.declare_subscriber(self.keys.state, zenoh.handlers.RingChannel(64))
                self._roll = session.declare_subscriber(f"{self.keys.prefix}/*/state", self._heard)
                self._pub = session.declare_publisher(self.keys.command)
                self._stopper = StopSender(session, self.keys, sender_id=self.sender_id, watch_state=False)
        except BaseException:
            pygame_host.release()
            raise
        self._update_widgets()

    # -- lifecycle ----------------------------------------------------------------------
    def __enter__(self) -> ConsoleApp:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        try:
            for ent in (self._sub, self._pub, self._roll):
                if ent is not None:
                    try:
                        ent.undeclare()
                    except Exception as exc:  # noqa: BLE001 - a closed session already undeclared it
                        log.debug("undeclaring a console entity: %s", exc)
            self._sub = self._pub = self._roll = None
            if self._stopper is not None:
                try:
                    self._stopper.close()
                except Exception as exc:  # noqa: BLE001 - a closed session already undeclared it
                    log.debug("undeclaring the console's stop publisher: %s", exc)
                self._stopper = None
        finally:
            if self._pg is not None:
                pygame_host.unsubscribe(self._inbox)
                pygame_host.release()
                self._pg = None

    # -- robot state ----------------------------------------------------------------------
    def _heard(self, sample: Any) -> None:
        # <prefix>/<robot>/state: the robot's name is the middle chunk.
        self.robots_heard.add(str(sample.key_expr).split("/")[-2])

    @property
    def decision(self) -> tw.DecisionState | None:
        return self.vm.decision

    def set_decision(self, d: tw.DecisionState) -> None:
        """Show ``d`` (what a received broadcast does; also for an offline view)."""
        if d.task != self.task:
            self.counters.states_rejected["task"] = self.counters.states_rejected.get("task", 0) + 1
            return
        prev = self.vm.decision
        if prev is None or prev.episode != d.episode:
            self.vm.trail_xy_m = []
        if prev is None or prev.decision_seq != d.decision_seq:
            self.vm.selected_radio = None
        pose = d.perception.believed_pose
        trail_point(self.vm.trail_xy_m, pose.x_m, pose.y_m)
        self.vm.decision = d
        self._last_state_t = time.monotonic()
        self.counters.states_received += 1
        self._update_widgets()

    def poll_state(self) -> int:
        """Take every broadcast that arrived; returns how many were shown."""
        if self._sub is None:
            return 0
        n = 0
        while (sample := self._sub.try_recv()) is not None:
            try:
                state = wire.decode_state(sample.payload.to_bytes())
                self._robot_says = why_nothing_applies(state)
                d = tw.decode_decision(state)
            except wire.WireError as exc:
                self.counters.states_rejected[exc.reason] = self.counters.states_rejected.get(exc.reason, 0) + 1
                continue
            except tw.StateLayoutError:
                self.counters.states_rejected["layout"] = self.counters.states_rejected.get("layout", 0) + 1
                continue
            self.set_decision(d)
            n += 1
        return n

    def _update_widgets(self) -> None:
        d = self.vm.decision
        res = tw.LOW if d is None else d.resolution
        self.radio.set_enabled(() if d is None else tw.radio_buttons_enabled(self.task, res))
        self.buttons["elaborate"].enabled = d is not None and d.resolution < tw.HIGH
        self.buttons["shoot"].enabled = self.buttons["dribble"].enabled = d is not None

    # -- teacher input --------------------------------------------------------------------
    def _target_at(self, pos: tuple[float, float]) -> tuple | None:
        px, py = pos
        for name, b in self.buttons.items():
            if b.hit(px, py):
                return ("button", name)
        i = self.radio.hit(px, py)
        if i is not None:
            return ("radio", i)
        d = self.vm.decision
        if (d is not None and d.task == tw.TASK_OBSTACLE and d.resolution == tw.HIGH
                and self.layout.field_rect.contains(px, py)):
            return ("field",)
        return None

    def handle_event(self, event: Any) -> wire.TeacherCommand | None:
        """One pygame event; returns the command it sent, if any."""
        pg = self._pg
        if event.type == pg.QUIT:
            self.running = False
            return None
        if event.type == pg.KEYDOWN:
            return self._key(event.key)
        if getattr(event, "button", 1) != 1:
            return None
        if event.type == pg.MOUSEBUTTONDOWN:
            self._clicks.press(self._target_at(event.pos))
            return None
        if event.type == pg.MOUSEBUTTONUP:
            target = self._clicks.release(self._target_at(event.pos))
            if target is None:
                self.counters.clicks_ignored += 1
                return None
            return self._activate(target, event.pos)
        return None

    def _key(self, key: int) -> wire.TeacherCommand | None:
        pg = self._pg
        if key in (pg.K_ESCAPE, pg.K_q):
            self.running = False
            return None
        if key == pg.K_SPACE:  # emergency STOP, the same key as in `mrmc estop`
            self.emergency_stop()
            return None
        if key == pg.K_e and self.buttons["elaborate"].visible and self.buttons["elaborate"].enabled:
            return self._activate(("button", "elaborate"), None)
        if key in (pg.K_s, pg.K_d) and self.task == tw.TASK_DRIBBLE and self.buttons["shoot"].enabled:
            return self._activate(("button", "shoot" if key == pg.K_s else "dribble"), None)
        if pg.K_1 <= key <= pg.K_9 and (key - pg.K_1) in self.radio.enabled:
            return self._activate(("radio", key - pg.K_1), None)
        return None

    def _activate(self, target: tuple, pos: tuple[float, float] | None) -> wire.TeacherCommand | None:
        d = self.vm.decision
        if d is None:
            self.counters.clicks_ignored += 1
            return None
        seq = self._cmd_seq + 1
        kind = target[0]
        if kind == "button" and target[1] == "elaborate":
            cmd = tw.elaborate_command(d, sequence=seq, sender_id=self.sender_id)
        elif kind == "button":
            kick = tw.ACTION_SHOOT if target[1] == "shoot" else tw.ACTION_DRIBBLE
            cmd = tw.correct_kick_command(d, kick, self.vm.selected_radio, sequence=seq, sender_id=self.sender_id)
        elif kind == "radio" and self.task == tw.TASK_DRIBBLE:
            # Choosing a dribble direction; the Dribble button sends it (click again to clear).
            i = target[1]
            self.vm.selected_radio = None if self.vm.selected_radio == i else i
            return None
        elif kind == "radio":
            cmd = tw.correct_direction_command(d, target[1], sequence=seq, sender_id=self.sender_id)
        elif kind == "field" and pos is not None:
            x_m, y_m = self.layout.px_to_field(*pos)
            cmd = tw.correct_point_command(d, x_m, y_m, sequence=seq, sender_id=self.sender_id)
        else:
            return None
        self._cmd_seq = seq
        self.send(cmd)
        return cmd

    def emergency_stop(self) -> None:
        """Emergency STOP (robot_side.safety.emergency_stop): the robot's safe posture until restarted.
        Sent whatever the decision state: a STOP never waits for anything."""
        if self._stopper is not None:
            self._stopper.stop()
        self.counters.stops_sent += 1
        self.vm.last_sent = "EMERGENCY STOP sent"
        log.warning("console: emergency STOP sent")

    def send(self, cmd: wire.TeacherCommand) -> None:
        """Publish a command (kept in ``sent`` and shown as the last one sent)."""
        if self._pub is not None:
            self._pub.put(wire.encode_command(cmd))
        self.sent.append(cmd)
        self.counters.commands_sent += 1
        self.vm.last_sent = f"#{cmd.decision_seq}: " + tw.describe_command(cmd, self.task)
        log.info("sent %s", self.vm.last_sent)

    # -- frames ---------------------------------------------------------------------------
    def _link_text(self) -> str:
        robot = self.keys.robot
        others = sorted(self.robots_heard - {robot})
        heard = f" (heard: {', '.join(others)}; choose with --robot)" if others else ""
        if self._last_state_t is None:
            return f"{robot}: no robot state yet" + (heard if self._sub is not None else " (offline)")
        age = time.monotonic() - self._last_state_t
        if age > LINK_STALE_S:
            return f"{robot}: robot silent for {age:.1f} s{heard}"
        return f"{robot}: robot state {age * 1e3:.0f} ms ago" + (f": {self._robot_says}" if self._robot_says else "")

    def draw(self) -> None:
        self.vm.link_text = self._link_text()
        draw_console(self._pg, self.surface, self.layout, self.vm, self.fonts, self.buttons, self.radio)

    def step(self) -> list[wire.TeacherCommand]:
        """One frame: events, robot state, drawing; returns the commands sent."""
        pygame_host.dispatch()
        sent = []
        while self._inbox:
            cmd = self.handle_event(self._inbox.popleft())
            if cmd is not None:
                sent.append(cmd)
        self.poll_state()
        self.draw()
        self._pg.display.flip()
        self.counters.frames += 1
        return sent

    def run(self, *, seconds: float | None = None, rate_hz: float = FRAME_RATE_HZ) -> ConsoleCounters:
        """Frames at ``rate_hz`` until quit or ``seconds`` pass (monotonic deadlines)."""
        period_ns = int(1e9 / rate_hz)
        start = time.monotonic_ns()
        end = None if seconds is None else start + int(seconds * 1e9)
        next_t = start
        while self.running and (end is None or time.monotonic_ns() < end):
            self.step()
            next_t += period_ns
            delay = next_t - time.monotonic_ns()
            if delay > 0:
                time.sleep(delay / 1e9)
            else:
                next_t = time.monotonic_ns()  # late: do not try to catch up with a burst
        return self.counters

    def save_screenshot(self, path: str | os.PathLike) -> str:
        """Draw the current frame and write it as a PNG; returns the path."""
        self.draw()
        self._pg.image.save(self.surface, os.fspath(path))
        return os.fspath(path)
