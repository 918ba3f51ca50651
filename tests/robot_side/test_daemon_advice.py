"""Advice operators given while the robot walks (thesis 4.2.2, fig. 4.4): wire -> daemon -> new cycle."""

import threading
import time

import numpy as np

from robot_side import wire
from robot_side.daemon import RobotDaemon
from robot_side.transport import Keys
from robot_side.walk.advice import (
    ScaleSwing,
    advice_command_fields,
    hip_roll_amplitude_rad,
)
from robot_side.walk.cycle import load_cycle


def _advice(seq, op):
    code, params = advice_command_fields(op)
    return wire.encode_command(wire.TeacherCommand(seq, time.monotonic_ns(), 9, wire.TeacherCommandKind.ADVICE,
                                                   0, code, 0, params))


def test_advice_revises_the_walk_cycle_being_played(tmp_path, daemon_config, connect_teacher):
    rrd = tmp_path / "walk.rrd"
    stop = threading.Event()
    with RobotDaemon(daemon_config, record_path=rrd) as daemon:
        before = hip_roll_amplitude_rad(daemon.cycle)
        teacher = connect_teacher()
        pub = teacher.declare_publisher(Keys("mrmc", "testbot").command)

        def advise():
            time.sleep(0.6)
            pub.put(_advice(0, ScaleSwing(0.5)))
            # Out of the live-step bounds: rejected and counted, the walk unchanged by it.
            bad = wire.TeacherCommand(1, time.monotonic_ns(), 9, wire.TeacherCommandKind.ADVICE, 0, 0, 0, (0.05,))
            pub.put(wire.encode_command(bad))
            time.sleep(0.5)
            stop.set()

        thread = threading.Thread(target=advise)
        thread.start()
        summary = daemon.run(seconds=5.0, stop_event=stop)
        thread.join()
        after = hip_roll_amplitude_rad(daemon.cycle)
    assert [a["operator"] for a in summary.advice] == ["ScaleSwing"]
    assert summary.advice_rejected == 1
    for side in ("L", "R"):
        assert np.isclose(after[side], 0.5 * before[side], rtol=1e-6)
    saved = load_cycle(summary.advice[0]["cycle"])
    assert saved.provenance["advice"][-1]["operator"] == "ScaleSwing"
    assert np.allclose(saved.commands_rad, daemon.cycle.commands_rad)
