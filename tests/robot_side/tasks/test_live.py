"""The live path: a task robot (real FieldWorld, real training code) broadcasts every decision
over real Zenoh loopback sessions to a headless ConsoleApp; scripted clicks come back as
commands, become fig. 3.3 feedback, and are stored once in the databases autonomous mode reads."""

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pygame
import pytest
import zenoh

from robot_side.link import task_wire as tw
from robot_side.link import wire
from robot_side.mc import CORRECT, ELABORATE, DemonstrationDatabase
from robot_side.tasks.live_cli import run_dribble, run_obstacle
from robot_side.tasks.obstacle import resolutions as R
from robot_side.tasks.obstacle.arbitrator import (
    DB_FILES,
    ELABORATION_FILE,
    ObstacleDatabases,
)
from robot_side.link.transport import Keys, loopback_endpoint, make_config
from teleop.console.app import ConsoleApp

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture
def sessions(tcp_port):
    robot = zenoh.open(make_config(listen=[loopback_endpoint(tcp_port)]))
    console = zenoh.open(make_config(connect=[loopback_endpoint(tcp_port)]))
    try:
        yield robot, console
    finally:
        console.close()
        robot.close()


class RobotThread:
    """Runs a live task function in a thread; keeps its summary or its exception."""

    def __init__(self, fn, *args, **kwargs):
        self.summary = None
        self.error = None

        def body():
            try:
                self.summary = fn(*args, **kwargs)
            except BaseException as exc:  # noqa: BLE001 - re-raised in the test's thread
                self.error = exc

        self.thread = threading.Thread(target=body, daemon=True)
        self.thread.start()

    def alive(self):
        return self.thread.is_alive()

    def join(self, timeout_s):
        self.thread.join(timeout_s)
        assert not self.thread.is_alive(), "the live robot did not finish"
        if self.error is not None:
            raise self.error
        return self.summary


def click(app, pos):
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, pos=pos, button=1))
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONUP, pos=pos, button=1))
    return app.step()


def wait_shown(app, robot, pred, timeout_s=15.0):
    """Step the console until the decision it shows satisfies ``pred``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        app.step()
        d = app.decision
        if d is not None and pred(d):
            return d
        if not robot.alive():
            if robot.error is not None:
                raise robot.error
            break
        time.sleep(0.01)
    raise AssertionError(f"the console never showed the expected decision (last: "
                         f"{None if app.decision is None else (app.decision.decision_seq, app.decision.resolution)})")


def wait_for(fn, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got = fn()
        if got:
            return got
        time.sleep(0.01)
    raise AssertionError("timed out")


def test_obstacle_training_over_the_console(sessions, tmp_path):
    robot_session, console_session = sessions
    keys = Keys("mrmc-live-test", "obstacle")
    db_dir = tmp_path / "db"
    seen: list[tw.DecisionState] = []
    collector = console_session.declare_subscriber(
        keys.state, lambda s: seen.append(tw.decode_decision(wire.decode_state(s.payload.to_bytes()))))
    with ConsoleApp(task="obstacle", session=console_session, keys=keys, sender_id=7) as app:
        robot = RobotThread(run_obstacle, robot_session, keys, mode="train", method="mrmc", trials=1,
                            config="empty", uncertainty="none", seed=3, db_dir=db_dir, wait_s=15.0,
                            session_id="live-test", max_decisions=2)
        # Decision 1 at low (nothing learnt yet): Elaborate.
        d1 = wait_shown(app, robot, lambda d: d.decision_seq == 1)
        assert d1.resolution == tw.LOW and d1.source == "model"
        sent = click(app, app.layout.elaborate_rect.centre)
        assert [(c.command, c.resolution, c.decision_seq) for c in sent] == [
            (wire.TeacherCommandKind.ELABORATE, tw.LOW, 1)]
        # The robot went one resolution finer for the same state (fig. 3.3 line 10).
        d1m = wait_shown(app, robot, lambda d: (d.decision_seq, d.resolution) == (1, tw.MEDIUM))
        slot = 8 if d1m.action_code != 8 else 0
        sent = click(app, app.radio.buttons[tw.slot_to_radio(tw.MEDIUM, slot)].centre)
        assert [(c.command, c.resolution, c.action_code) for c in sent] == [
            (wire.TeacherCommandKind.CORRECT, tw.MEDIUM, slot)]
        # The robot shows what it now does: the teacher's slot (a broadcast the console may
        # pass over within one frame, so a second subscriber collects every one).
        shown = wait_for(lambda: [d for d in seen if d.decision_seq == 1 and d.source == "teacher"])
        assert [d.action_code for d in shown] == [slot] and shown[0].resolution == tw.MEDIUM
        # Decision 2: elaborate down to high, then click the destination on the field.
        elaborated_2 = []
        while True:
            d2 = wait_shown(app, robot, lambda d: d.decision_seq == 2 and d.source != "teacher"
                            and d.resolution not in elaborated_2)
            if d2.resolution == tw.HIGH:
                break
            assert click(app, app.layout.elaborate_rect.centre)
            elaborated_2.append(d2.resolution)
        pose2 = d2.perception.believed_pose
        target = (pose2.x_m + 0.9, pose2.y_m - 0.4)
        sent = click(app, app.layout.field_to_px(*target))
        assert len(sent) == 1 and sent[0].action_code == tw.ACTION_POINT
        point = tw.point_params(sent[0])
        summary = robot.join(20.0)
    collector.undeclare()

    assert summary["results"][0]["decisions"] == 2
    # Executed: decision 1 walked to the medium slot's destination, decision 2 to the clicked point.
    dest = summary["results"][0]["destinations_xy_m"]
    np.testing.assert_allclose(dest[0], R.destination(d1.perception.believed_pose,
                                                      R.f_action(R.MEDIUM)(np.array([float(slot)]))), atol=2e-3)
    np.testing.assert_allclose(dest[1], point, atol=2e-3)
    assert summary["commands"]["commands_used"] == 3 + len(elaborated_2)
    assert summary["demonstrations_stored"] == {
        "correct_low": 0, "correct_medium": 1, "correct_high": 1,
        "elaborate_low": 1 + elaborated_2.count(tw.LOW), "elaborate_medium": elaborated_2.count(tw.MEDIUM),
        "elaborate_high": 0}
    assert summary["link"]["commands_accepted"] == 3 + len(elaborated_2)

    # Stored once, in ObstacleDatabases' files (what autonomous mode reads), nowhere else.
    assert sorted(p.name for p in db_dir.iterdir()) == sorted([*DB_FILES, ELABORATION_FILE])
    with ObstacleDatabases(db_dir, readonly=True) as dbs:
        elab = dbs.elaborations.query()
        assert list(elab.kind) == [ELABORATE] * (1 + len(elaborated_2))
        assert list(elab.resolution) == [tw.LOW, *elaborated_2]
        assert elab.states.shape == (1 + len(elaborated_2), R.FINEST_DIM)
        # The finest representation of the state the console showed (float32 on the wire).
        np.testing.assert_allclose(elab.states[0], R.finest_state(d1.perception), rtol=1e-5, atol=1e-3)
        assert len(dbs.corrections[R.LOW].query()) == 0
        med = dbs.corrections[R.MEDIUM].query()
        assert list(med.kind) == [CORRECT] and list(med.resolution) == [R.MEDIUM]
        np.testing.assert_array_equal(med.actions, [[float(slot)]])
        np.testing.assert_array_equal(med.states[0], R.f_state(R.MEDIUM)(R.finest_state(d1.perception)))
        high = dbs.corrections[R.HIGH].query()
        assert list(high.kind) == [CORRECT] and list(high.resolution) == [R.HIGH]
        assert high.states.shape == (1, R.FINEST_DIM)
        np.testing.assert_allclose(high.actions[0], R.relative_action(pose2, *point), rtol=1e-4, atol=1e-3)
        assert set(med.session) == {"live-test"}

    # Autonomous mode (fig. 3.4) reads these databases: in the same first state the stored
    # elaboration sends it to medium, where the teacher's slot is reused.
    auto = run_obstacle(robot_session, Keys("mrmc-live-test", "obstacle-auto"), mode="auto", method="mrmc",
                        trials=1, config="empty", uncertainty="none", seed=3, db_dir=db_dir, max_decisions=1)
    assert auto["results"][0]["actions"] == {"medium_correction": 1}
    np.testing.assert_allclose(auto["results"][0]["destinations_xy_m"][0], dest[0], atol=1e-6)


def test_single_resolution_refuses_elaborate_and_takes_the_correction(sessions, tmp_path):
    robot_session, console_session = sessions
    keys = Keys("mrmc-live-test", "lowmc")
    db_dir = tmp_path / "db"
    with ConsoleApp(task="obstacle", session=console_session, keys=keys, sender_id=8) as app:
        robot = RobotThread(run_obstacle, robot_session, keys, mode="train", method="low_mc", trials=1,
                            config="empty", uncertainty="none", seed=4, db_dir=db_dir, wait_s=15.0,
                            max_decisions=1)
        d = wait_shown(app, robot, lambda d: d.decision_seq == 1)
        assert d.resolution == tw.LOW
        assert click(app, app.layout.elaborate_rect.centre)  # low_mc has nothing finer to go to
        time.sleep(0.3)
        sent = click(app, app.radio.buttons[tw.slot_to_radio(tw.LOW, 4)].centre)
        assert [(c.resolution, c.action_code) for c in sent] == [(tw.LOW, 4)]
        summary = robot.join(20.0)
    assert summary["commands"]["commands_refused"] == {"no_finer": 1}
    assert summary["demonstrations_stored"]["correct_low"] == 1
    assert summary["demonstrations_stored"]["elaborate_low"] == 0
    with ObstacleDatabases(db_dir, readonly=True) as dbs:
        assert len(dbs.elaborations.query()) == 0
        np.testing.assert_array_equal(dbs.corrections[R.LOW].query().actions, [[4.0]])


def test_dribble_shoot_and_dribble_over_the_console_are_first_level_corrections(sessions, tmp_path):
    from robot_side.tasks.dribble.correction import LEVEL_ACTION, decode_action
    from robot_side.tasks.dribble.state import STATE_DIM, from_perception

    robot_session, console_session = sessions
    keys = Keys("mrmc-live-test", "dribble")
    db_dir = tmp_path / "db"
    clicked: list[tw.DecisionState] = []
    with ConsoleApp(task="dribble", session=console_session, keys=keys, sender_id=9) as app:
        robot = RobotThread(run_dribble, robot_session, keys, mode="train", method="mc", trials=1,
                            config="case1", uncertainty="none", seed=1, db_dir=db_dir, wait_s=15.0,
                            timeout_s=120.0)
        deadline = time.monotonic() + 20.0
        while robot.alive() and time.monotonic() < deadline:
            app.step()
            d = app.decision
            if d is not None and d.source != "teacher" and (not clicked or d.decision_seq > clicked[-1].decision_seq):
                if not clicked:
                    # First decision: choose direction slot 11 on the arc, then Dribble.
                    assert click(app, app.radio.buttons[11].centre) == []
                    sent = click(app, app.layout.dribble_rect.centre)
                    expect = (tw.ACTION_DRIBBLE, 11)
                else:
                    sent = click(app, app.layout.shoot_rect.centre)
                    expect = (tw.ACTION_SHOOT, None)
                assert [(c.command, c.action_code, tw.dribble_direction_slot(c), c.decision_seq) for c in sent] == [
                    (wire.TeacherCommandKind.CORRECT, *expect, d.decision_seq)]
                clicked.append(d)
            time.sleep(0.01)
        summary = robot.join(20.0)
    n = len(clicked)
    assert n >= 2, "the episode ended before a second decision"
    assert summary["results"][0]["corrections"] == n
    assert summary["demonstrations_stored"] == {"action": n, "direction": 0}
    # Every executed decision was the teacher's: Dribble towards slot 11, then Shoot.
    assert summary["results"][0]["actions"] == (
        [[tw.ACTION_DRIBBLE, 11, "correction"]] + [[tw.ACTION_SHOOT, None, "correction"]] * (n - 1))
    with DemonstrationDatabase(db_dir / "dribble_corrections.mrmcdemo", readonly=True) as db:
        demos = db.query()
    assert list(demos.kind) == [CORRECT] * n and list(demos.resolution) == [LEVEL_ACTION] * n
    assert demos.states.shape == (n, STATE_DIM)
    assert [decode_action(a) for a in demos.actions] == [(tw.ACTION_DRIBBLE, 11)] + [(tw.ACTION_SHOOT, None)] * (n - 1)
    np.testing.assert_allclose(demos.states[0], from_perception(clicked[0].perception).vector(), rtol=1e-5,
                               atol=1e-3)


def test_cli_auto_mode_publishes_each_decision_without_a_console(tcp_port, tmp_path):
    keys = Keys("mrmc-live-test", "auto")
    got: list[wire.RobotState] = []
    with zenoh.open(make_config(listen=[loopback_endpoint(tcp_port)])) as listener:
        sub = listener.declare_subscriber(keys.state, lambda s: got.append(wire.decode_state(s.payload.to_bytes())))
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        proc = subprocess.run(
            [sys.executable, "-c", "import sys; from tools.cli import main; sys.exit(main(sys.argv[1:]))",
             "task", "obstacle", "--mode", "auto", "--trials", "1", "--json",
             "--config", "empty", "--uncertainty", "none", "--db-dir", str(tmp_path / "none"),
             "--connect", loopback_endpoint(tcp_port), "--prefix", keys.prefix, "--robot", keys.robot],
            check=False, cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
        time.sleep(0.2)
        sub.undeclare()
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout)
    assert summary["mode"] == "auto" and summary["trials"] == 1
    decisions = summary["results"][0]["decisions"]
    assert decisions >= 1 and summary["commands"]["published"] == decisions
    assert summary["demonstrations_stored"] == {}
    # The subscriber saw the robot's decisions (the first may precede the route).
    seqs = sorted({tw.decode_decision(m).decision_seq for m in got})
    assert len(seqs) >= decisions - 1 and seqs[-1] == decisions
    assert {tw.decode_decision(m).task for m in got} == {"obstacle"}
    assert not (tmp_path / "none").exists()  # autonomous mode creates no databases
