import threading
import time

import pytest
import zenoh

from robot_side.link.transport import Keys, loopback_endpoint, make_config
from robot_side.link.wire import CorrectionSpace, RobotState, decode_correction, encode_state
from teleop.devices.scripted.configuration_scripted import ScriptedConfig
from teleop.devices.scripted.scripted import ScriptedTeacher
from teleop.live_view import TerminalView
from teleop.profiles import load_profile
from teleop.publisher import main as publish


def test_publisher_streams_1khz_over_real_zenoh(tcp_port):
    keys = Keys(prefix="mrmctest", robot=f"r{tcp_port}")
    received: list[bytes] = []
    with zenoh.open(make_config(listen=[loopback_endpoint(tcp_port)])) as robot:
        # Callbacks only hand data over.
        sub = robot.declare_subscriber(keys.correction, lambda s: received.append(s.payload.to_bytes()))
        state_pub = robot.declare_publisher(keys.state)
        stop_states = threading.Event()

        def broadcast_states():  # the robot daemon's 50 Hz state broadcast
            k = 0
            while not stop_states.is_set():
                state_pub.put(encode_state(RobotState(
                    k, time.monotonic_ns(), k, k % 50, 0, 0, False, False,
                    sensors=(0.0, 0.0, -9.8, 0.0, 0.0, 0.1, 0.0))))
                k += 1
                time.sleep(0.02)

        broadcaster = threading.Thread(target=broadcast_states, daemon=True)
        broadcaster.start()
        teacher = ScriptedTeacher(ScriptedConfig(script="balance", start_delay_s=0.2,
                                                 window_on_s=0.5, window_off_s=0.2, reaction_delay_s=0.05))
        view = TerminalView(("a", "b", "c", "d"))
        try:
            stats = publish(make_config(connect=[loopback_endpoint(tcp_port)]), keys,
                            device=teacher, profile=load_profile("scripted_joint"),
                            rate_hz=1000.0, seconds=1.0, sender_id=0xABCD, view=view)
        finally:
            stop_states.set()
            broadcaster.join()
        time.sleep(0.2)  # let the last samples arrive
        sub.undeclare()

    assert stats.sent <= 1010, stats
    # The full rate, or a shortfall the pacer counted (under CPU starvation it re-anchors
    # rather than bursting); far above the robot's 50 Hz either way.
    assert stats.sent >= 900 or (stats.overruns > 0 and stats.sent >= 300), stats
    assert stats.device_errors == 0 and stats.disconnected_ticks == 0
    samples = [decode_correction(b) for b in received]
    stream, release = samples[:-1], samples[-1]
    assert len(stream) >= 0.9 * stats.sent, (len(stream), stats)
    seqs = [s.sequence for s in stream]
    assert all(b > a for a, b in zip(seqs, seqs[1:]))
    assert all(s.sender_id == 0xABCD and s.space is CorrectionSpace.JOINT for s in samples)
    times = [s.t_send_mono_ns for s in stream]
    assert all(b >= a for a, b in zip(times, times[1:]))
    # Deadman windows: some held with a non-zero correction, some not held.
    held = [s for s in stream if s.deadman]
    assert held and len(held) < len(stream)
    assert any(abs(v) > 1e-4 for s in held for v in s.values)
    assert all(abs(v) <= 0.1 + 1e-6 for s in stream for v in s.values)  # the profile's clamp
    assert all(s.buttons & 1 for s in held)
    # The robot state reached the scripted teacher, which then reacted to the lean.
    assert stats.states_received > 10 and teacher.used_state_ticks > 0
    assert stats.device_counters["used_state_ticks"] == teacher.used_state_ticks
    assert any(s.values[0] < 0 for s in held)  # -gain * AngleX * gamma
    # The last sample releases: no deadman, zero values, right after the stream.
    assert not release.deadman and release.values == (0.0,) * 4
    assert release.sequence == stats.sent
    assert view.lines >= 1


def test_publisher_stops_on_event_and_closes(tcp_port):
    keys = Keys(prefix="mrmctest", robot=f"s{tcp_port}")
    stop = threading.Event()
    timer = threading.Timer(0.3, stop.set)
    timer.start()
    t0 = time.monotonic()
    stats = publish(make_config(listen=[loopback_endpoint(tcp_port)]), keys,
                    device=ScriptedTeacher(script="idle"), profile=load_profile("scripted_joint"),
                    rate_hz=500.0, stop=stop)
    assert time.monotonic() - t0 < 2.0
    assert 0 < stats.sent < 500 and stats.deadman_ticks == 0


class _UnplugScenario:
    """A LiveView that unplugs and re-plugs the virtual gamepad from inside the loop thread
    (SDL's virtual joystick is driven from the thread that owns pygame)."""

    def __init__(self, vg):
        self.vg = vg
        self.t0 = time.monotonic()
        self.state = "plugged"

    def update(self, reading, conditioned, link, stats):
        t = time.monotonic() - self.t0
        if self.state == "plugged" and t > 0.4:
            self.vg.unplug()
            self.state = "unplugged"
        elif self.state == "unplugged" and t > 0.8:
            self.vg.plug()
            self.vg.set_axis(0, 0.5)
            self.vg.set_button(5, True)
            self.state = "replugged"

    def close(self):
        pass


def test_gamepad_stream_reports_no_deadman_while_unplugged(tcp_port):
    from teleop.devices.gamepad.gamepad import Gamepad
    from teleop.devices.gamepad.virtual import VirtualGamepad

    keys = Keys(prefix="mrmctest", robot=f"g{tcp_port}")
    received: list[bytes] = []
    with zenoh.open(make_config(listen=[loopback_endpoint(tcp_port)])) as robot:
        robot.declare_subscriber(keys.correction, lambda s: received.append(s.payload.to_bytes()))
        with VirtualGamepad() as vg:
            vg.set_axis(0, 0.5)
            vg.set_button(5, True)  # gamepad_joint's deadman (RB)
            scenario = _UnplugScenario(vg)
            stats = publish(make_config(connect=[loopback_endpoint(tcp_port)]), keys,
                            device=Gamepad(), profile=load_profile("gamepad_joint"),
                            rate_hz=1000.0, seconds=1.2, view=scenario)
        time.sleep(0.2)
    assert scenario.state == "replugged"
    samples = [decode_correction(b) for b in received][:-1]
    # held -> released while gone -> held again, in that order
    runs = []
    for s in samples:
        if not runs or runs[-1][0] != s.deadman:
            runs.append([s.deadman, 0])
        runs[-1][1] += 1
    assert [r[0] for r in runs] == [True, False, True], runs
    gone = [s for s in samples if not s.deadman]
    assert all(s.values == (0.0,) * 4 and s.buttons == 0 for s in gone)
    assert 150 <= stats.disconnected_ticks <= 600, stats
    assert stats.device_counters["plug_events"] == 2
    assert samples[-1].values[0] == pytest.approx(0.1 * (0.5 - 0.08), abs=1e-3)
