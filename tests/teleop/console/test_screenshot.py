"""`mrmc console --demo --screenshot`: a headless run writes a PNG that shows the decision."""

import json
import math

import pygame

from robot_side.link import task_wire as tw
from robot_side.tasks.console_link import sample_decision
from teleop.console.view import ConsoleLayout
from tools.cli import main as mrmc


def _pixel(img, xy):
    return img.get_at(xy)[:3]


def test_console_cli_demo_writes_a_screenshot_of_the_state(tmp_path, capsys):
    png = tmp_path / "console.png"
    rc = mrmc(["console", "--task", "obstacle", "--demo", "--resolution", "low", "--seconds", "0.4",
               "--screenshot", str(png), "--db-dir", str(tmp_path / "db"), "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["screenshot"] == str(png) and out["frames"] >= 3 and out["states_received"] >= 1
    assert out["states_rejected"] == {} and out["demo_robot"]["published"] >= 3
    img = pygame.image.load(str(png))
    layout = ConsoleLayout()
    assert img.get_size() == layout.size
    d = sample_decision("obstacle", resolution=tw.LOW)
    pose = d.perception.believed_pose
    occ = tw.occupancy(d)
    assert occ[2] and not occ[0]

    def at(bearing_rad, r_m=0.8):
        a = pose.theta_rad + bearing_rad
        return layout.field_to_px(pose.x_m + r_m * math.cos(a), pose.y_m + r_m * math.sin(a))

    r, g, b = _pixel(img, at(0.0))  # low slot 2: occupied -> red
    assert r > g + 60, (r, g, b)
    r, g, b = _pixel(img, at(math.radians(-72)))  # low slot 0: free -> green
    assert g > r + 60, (r, g, b)
    # The opponent goal is drawn yellow at the right end.
    r, g, b = _pixel(img, layout.field_to_px(3.2, 0.0))
    assert r > 200 and g > 180 and b < 100


def test_offline_view_keeps_the_path_and_keys_send_commands(tmp_path):
    import dataclasses

    from robot_side.link import wire
    from robot_side.link.field_geometry import Pose2D
    from teleop.console.app import ConsoleApp
    from teleop.console.view import PATH

    with ConsoleApp(task="obstacle") as app:
        base = sample_decision("obstacle", resolution=tw.MEDIUM, decision_seq=1, episode=1)
        for k in range(5):
            p = Pose2D(-2.0 + 0.2 * k, -1.0, 0.0)
            app.set_decision(dataclasses.replace(
                base, decision_seq=1 + k // 2, perception=dataclasses.replace(base.perception, believed_pose=p)))
        assert app.vm.trail_xy_m == [(-2.0 + 0.2 * k, -1.0) for k in range(5)]
        png = app.save_screenshot(tmp_path / "path.png")
        img = pygame.image.load(png)
        # Between two trail points, away from the robot and its slots' front.
        assert _pixel(img, app.layout.field_to_px(-1.9, -1.0)) == PATH
        cmd = app.handle_event(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_e))
        assert cmd is not None and cmd.command == wire.TeacherCommandKind.ELABORATE and cmd.decision_seq == 3
        cmd = app.handle_event(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_2))
        assert cmd is not None and (cmd.resolution, cmd.action_code) == (tw.MEDIUM, 1)
        app.set_decision(dataclasses.replace(base, episode=2))
        assert len(app.vm.trail_xy_m) == 1
        assert app.handle_event(pygame.event.Event(pygame.QUIT)) is None and not app.running


def test_announcer_is_silent_without_a_speech_engine():
    from robot_side.tasks.console_link import Announcer, describe_decision

    assert not Announcer(program="no-such-speech-engine-here").say("hello")
    text = describe_decision(sample_decision("obstacle", resolution=tw.LOW))
    assert text.startswith("low.") and "free slots 0 1" in text


def test_the_action_text_names_the_direction_the_arc_highlights():
    import dataclasses
    import re

    from teleop.console.view import action_text, robot_direction

    layout = ConsoleLayout()
    for task, resolutions in (("obstacle", (tw.LOW, tw.MEDIUM)), ("dribble", (tw.LOW,))):
        radio = layout.make_radio_arc(task)
        for resolution in resolutions:
            base = sample_decision(task, resolution=resolution)
            slots = range(tw.RESOLUTION_SLOTS[resolution]) if task == "obstacle" else [tw.ACTION_DRIBBLE]
            for slot in slots:
                d = dataclasses.replace(base, action_code=slot)
                highlighted = robot_direction(d, radio)
                assert highlighted is not None
                named = re.search(r"direction (\d+)", action_text(d, radio))
                assert named and int(named.group(1)) == highlighted + 1, (task, resolution, slot)
