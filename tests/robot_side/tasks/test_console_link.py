"""Scripted clicks on the headless console reach a real TaskRobotLink over real Zenoh
loopback sessions as the right TeacherCommand, and land in the right database."""

import itertools
import socket
import time

import numpy as np
import pygame
import pytest
import zenoh

from robot_side.link import task_wire as tw
from robot_side.link import wire
from robot_side.mc import CORRECT, ELABORATE, DemonstrationDatabase
from robot_side.tasks.console_link import (
    TaskRobotLink,
    database_paths,
    open_task_databases,
    sample_decision,
)
from robot_side.tasks.obstacle import resolutions as res
from robot_side.link.transport import Keys, loopback_endpoint, make_config
from teleop.console.app import ConsoleApp

_robots = itertools.count()


@pytest.fixture(scope="module")
def sessions():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    robot = zenoh.open(make_config(listen=[loopback_endpoint(port)]))
    console = zenoh.open(make_config(connect=[loopback_endpoint(port)]))
    try:
        yield robot, console
    finally:
        console.close()
        robot.close()


class Rig:
    """A task robot (link + databases) and a console on the two sessions, one robot name each."""

    def __init__(self, sessions, tmp_path, task):
        robot_session, console_session = sessions
        self.keys = Keys("mrmc-test", f"r{next(_robots)}")
        self.folder = tmp_path
        self.task = task
        self.dbs = open_task_databases(tmp_path, task)
        self.link = TaskRobotLink(robot_session, self.keys, task=task, databases=self.dbs, session_id="t")
        self.app = ConsoleApp(task=task, session=console_session, keys=self.keys, sender_id=5)

    def show(self, decision, timeout_s=5.0):
        """Publish until the console shows this decision (the first puts may precede the route)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.link.publish(decision)
            self.app.step()
            d = self.app.decision
            if d is not None and (d.decision_seq, d.resolution) == (decision.decision_seq, decision.resolution):
                return
            time.sleep(0.01)
        raise AssertionError("the console never showed the robot's decision")

    def click(self, pos, release_pos=None):
        pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, pos=pos, button=1))
        pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONUP, pos=release_pos or pos, button=1))
        return self.app.step()

    def close(self):
        self.app.close()
        self.link.close()
        self.dbs.close()


@pytest.fixture
def rig_factory(sessions, tmp_path):
    made = []

    def make(task):
        r = Rig(sessions, tmp_path / f"{task}{len(made)}", task)
        made.append(r)
        return r
    yield make
    for r in made:
        r.close()


def _reread(path):
    db = DemonstrationDatabase.load(path)
    return db


def test_elaborate_click_reaches_the_robot_and_the_elaboration_database(rig_factory):
    rig = rig_factory("obstacle")
    d = sample_decision("obstacle", resolution=tw.LOW, decision_seq=17)
    rig.show(d)
    sent = rig.click(rig.app.layout.elaborate_rect.centre)
    assert len(sent) == 1
    got = rig.link.wait_for_command(3.0)
    assert len(got) == 1 and got[0].accepted, got
    cmd = got[0].command
    assert cmd.command == wire.TeacherCommandKind.ELABORATE
    assert (cmd.resolution, cmd.decision_seq, cmd.sender_id) == (tw.LOW, 17, 5)
    corr_paths, elab_path = database_paths(rig.folder, "obstacle")
    elab = _reread(elab_path).query()
    assert len(elab) == 1 and elab.kind[0] == ELABORATE and elab.resolution[0] == tw.LOW
    # Stored in the finest representation (thesis fig. 3.3 line 9), from the robot's own perception.
    np.testing.assert_allclose(elab.states[0], res.finest_state(d.perception))
    assert elab.states.shape == (1, res.FINEST_DIM) and elab.tick[0] == 17
    assert all(len(_reread(p)) == 0 for p in corr_paths)


def test_radio_click_at_low_sends_correct_to_the_low_database(rig_factory):
    rig = rig_factory("obstacle")
    d = sample_decision("obstacle", resolution=tw.LOW, decision_seq=3)
    rig.show(d)
    button = rig.app.radio.buttons[6]  # enabled at low: low slot 3
    sent = rig.click(button.centre)
    assert [c.action_code for c in sent] == [3]
    got = rig.link.wait_for_command(3.0)
    assert len(got) == 1 and got[0].accepted
    cmd = got[0].command
    assert (cmd.command, cmd.resolution, cmd.action_code, cmd.decision_seq) == (
        wire.TeacherCommandKind.CORRECT, tw.LOW, 3, 3)
    corr_paths, elab_path = database_paths(rig.folder, "obstacle")
    low = _reread(corr_paths[tw.LOW]).query()
    assert len(low) == 1 and low.kind[0] == CORRECT and low.resolution[0] == tw.LOW
    np.testing.assert_array_equal(low.actions[0], [3.0])
    np.testing.assert_array_equal(low.states[0], res.f_state(tw.LOW)(res.finest_state(d.perception)))
    assert len(_reread(corr_paths[tw.MEDIUM])) == 0 and len(_reread(corr_paths[tw.HIGH])) == 0
    assert len(_reread(elab_path)) == 0


def test_disabled_radio_buttons_and_slid_clicks_send_nothing(rig_factory):
    rig = rig_factory("obstacle")
    rig.show(sample_decision("obstacle", resolution=tw.LOW, decision_seq=4))
    for b in (1, 3, 5, 7):
        assert rig.click(rig.app.radio.buttons[b].centre) == []
    # Pressed on one enabled button, released on another: no click.
    assert rig.click(rig.app.radio.buttons[0].centre, rig.app.radio.buttons[2].centre) == []
    # The field is no destination input at low.
    assert rig.click(rig.app.layout.field_to_px(1.0, 0.0)) == []
    assert rig.app.sent == []
    assert rig.link.wait_for_command(0.3) == []
    assert rig.link.counters.commands_accepted == 0


def test_medium_enables_all_nine_and_high_none(rig_factory):
    rig = rig_factory("obstacle")
    rig.show(sample_decision("obstacle", resolution=tw.MEDIUM, decision_seq=5))
    sent = rig.click(rig.app.radio.buttons[7].centre)
    assert [(c.resolution, c.action_code) for c in sent] == [(tw.MEDIUM, 7)]
    got = rig.link.wait_for_command(3.0)
    assert got and got[0].accepted
    rig.show(sample_decision("obstacle", resolution=tw.HIGH, decision_seq=5))
    for b in range(9):
        assert rig.click(rig.app.radio.buttons[b].centre) == []
    # No resolution finer than high: the Elaborate button is disabled there.
    assert rig.click(rig.app.layout.elaborate_rect.centre) == []
    medium = _reread(database_paths(rig.folder, "obstacle")[0][tw.MEDIUM]).query()
    np.testing.assert_array_equal(medium.actions[:, 0], [7.0])


def test_field_click_at_high_sends_the_destination_point(rig_factory):
    rig = rig_factory("obstacle")
    d = sample_decision("obstacle", resolution=tw.HIGH, decision_seq=9)
    rig.show(d)
    target = (1.5, -0.8)
    px = rig.app.layout.field_to_px(*target)
    sent = rig.click(px)
    assert len(sent) == 1
    got = rig.link.wait_for_command(3.0)
    assert len(got) == 1 and got[0].accepted
    cmd = got[0].command
    assert (cmd.command, cmd.resolution, cmd.action_code, cmd.decision_seq) == (
        wire.TeacherCommandKind.CORRECT, tw.HIGH, tw.ACTION_POINT, 9)
    # One pixel is 1 cm at the default layout.
    assert tw.point_params(cmd) == pytest.approx(target, abs=0.011)
    high = _reread(database_paths(rig.folder, "obstacle")[0][tw.HIGH]).query()
    assert len(high) == 1
    expect = res.relative_action(d.perception.believed_pose, *tw.point_params(cmd))
    np.testing.assert_allclose(high.actions[0], expect)
    np.testing.assert_allclose(high.states[0], res.finest_state(d.perception))


def test_dribble_console_shoot_and_dribble_with_a_direction(rig_factory):
    rig = rig_factory("dribble")
    d = sample_decision("dribble", decision_seq=21)
    rig.show(d)
    assert rig.click(rig.app.layout.shoot_rect.centre)[0].action_code == tw.ACTION_SHOOT
    got = rig.link.wait_for_command(3.0)
    assert len(got) == 1 and got[0].accepted
    # Choose direction slot 11, then Dribble.
    assert rig.click(rig.app.radio.buttons[11].centre) == []
    sent = rig.click(rig.app.layout.dribble_rect.centre)
    assert [(c.action_code, tw.dribble_direction_slot(c)) for c in sent] == [(tw.ACTION_DRIBBLE, 11)]
    deadline = time.monotonic() + 3.0
    while len(got) < 2 and time.monotonic() < deadline:
        got += rig.link.wait_for_command(0.5)
    assert len(got) == 2 and got[1].accepted
    from robot_side.tasks.dribble.correction import decode_action
    from robot_side.tasks.dribble.state import from_perception

    (path,), _ = database_paths(rig.folder, "dribble")
    demos = _reread(path).query()
    assert [decode_action(a) for a in demos.actions] == [(tw.ACTION_SHOOT, None), (tw.ACTION_DRIBBLE, 11)]
    np.testing.assert_allclose(demos.states[0], from_perception(d.perception).vector())


def test_commands_for_another_decision_are_refused(rig_factory):
    rig = rig_factory("obstacle")
    d1 = sample_decision("obstacle", resolution=tw.LOW, decision_seq=30)
    rig.show(d1)
    rig.app.send(tw.elaborate_command(sample_decision("obstacle", decision_seq=29), sequence=99, sender_id=5))
    rig.app.send(tw.correct_direction_command(
        sample_decision("obstacle", resolution=tw.MEDIUM, decision_seq=30), 1, sequence=100, sender_id=5))
    got = []
    deadline = time.monotonic() + 3.0
    while len(got) < 2 and time.monotonic() < deadline:
        got += rig.link.wait_for_command(0.5)
    assert [(g.accepted, g.reason) for g in got] == [(False, "stale"), (False, "resolution")]
    corr_paths, elab_path = database_paths(rig.folder, "obstacle")
    assert len(_reread(elab_path)) == 0 and all(len(_reread(p)) == 0 for p in corr_paths)


def test_space_sends_an_emergency_stop_the_robot_side_latches(sessions, rig_factory):
    """The console's STOP key reaches the robot side's emergency stop over real Zenoh."""
    from robot_side.safety.emergency_stop import EmergencyStop

    robot_session, _ = sessions
    rig = rig_factory(tw.TASK_OBSTACLE)
    estop = EmergencyStop().subscribe(robot_session, rig.keys)
    try:
        time.sleep(0.3)  # the route for the new subscriber
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_SPACE))
        rig.app.step()  # no decision shown: a STOP never waits for one
        deadline = time.monotonic() + 5.0
        state = estop.poll(1)
        while not state.stopped and time.monotonic() < deadline:
            time.sleep(0.01)
            state = estop.poll(1)
        assert state.stopped and state.stopped_by == 5 and state.cause == "stop_command"
        assert rig.app.counters.stops_sent == 1 and rig.app.counters.commands_sent == 0
    finally:
        estop.close()


@pytest.mark.parametrize(("flags", "said"), [({"stopped": True}, "EMERGENCY STOPPED"),
                                             ({"waiting_estop": True}, "waiting for E-stop check-in")])
def test_the_console_says_why_nothing_applies(sessions, flags, said):
    import dataclasses

    robot_session, console_session = sessions
    keys = Keys("mrmc-test", f"r{next(_robots)}")
    pub = robot_session.declare_publisher(keys.state)
    app = ConsoleApp(task="obstacle", session=console_session, keys=keys, sender_id=5)
    try:
        state = dataclasses.replace(tw.encode_decision(sample_decision("obstacle"), sequence=1), **flags)
        deadline = time.monotonic() + 5.0
        while app.decision is None and time.monotonic() < deadline:
            pub.put(wire.encode_state(state))
            app.step()
            time.sleep(0.01)
        assert app.decision is not None
        assert app.vm.link_text.endswith(f": {said}"), app.vm.link_text
    finally:
        app.close()
        pub.undeclare()
