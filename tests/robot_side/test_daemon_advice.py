"""Advice operators given while the robot walks (thesis 4.2.2, fig. 4.4): wire -> daemon -> new cycle,
under the lease and deadman rules, de-duplicated, rate-limited and bounded (robot_side.walk.advice_gate)."""

import threading
import time

import numpy as np

from robot_side.link import wire
from robot_side.daemon import RobotDaemon
from robot_side.link.transport import Keys
from robot_side.walk.advice import (
    ChangeArms,
    ChangeFeetDistance,
    ScaleSwing,
    advice_command_fields,
    hip_roll_amplitude_rad,
)
from robot_side.walk.cycle import load_cycle

KEYS = Keys("mrmc", "testbot")
HOLDER = 9


def _advice(seq, op, sender=HOLDER):
    code, params = advice_command_fields(op)
    return wire.encode_command(wire.TeacherCommand(seq, time.monotonic_ns(), sender, wire.TeacherCommandKind.ADVICE,
                                                   0, code, 0, params))


class HoldingTeacher:
    """Streams zero corrections with the deadman held at 200 Hz from HOLDER: it holds the lease."""

    def __init__(self, session, *, deadman=True):
        self.pub = session.declare_publisher(KEYS.correction)
        self.deadman = deadman
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        seq = 0
        while not self.stop.is_set():
            self.pub.put(wire.encode_correction(wire.CorrectionSample(
                seq, time.monotonic_ns(), HOLDER, (0.0,) * 4, 0, self.deadman)))
            seq += 1
            time.sleep(0.005)

    def close(self):
        self.stop.set()
        self.thread.join()


def test_advice_revises_the_walk_cycle_being_played(tmp_path, daemon_config, connect_teacher):
    rrd = tmp_path / "walk.rrd"
    stop = threading.Event()
    with RobotDaemon(daemon_config, record_path=rrd) as daemon:
        before = hip_roll_amplitude_rad(daemon.cycle)
        teacher = connect_teacher()
        holder = HoldingTeacher(teacher)
        pub = teacher.declare_publisher(KEYS.command)

        def advise():
            time.sleep(0.6)
            pub.put(_advice(0, ScaleSwing(0.5)))
            # Out of the live-step bounds: rejected and counted, the walk unchanged by it.
            bad = wire.TeacherCommand(1, time.monotonic_ns(), HOLDER, wire.TeacherCommandKind.ADVICE, 0, 0, 0, (0.05,))
            pub.put(wire.encode_command(bad))
            time.sleep(0.5)
            stop.set()

        thread = threading.Thread(target=advise)
        thread.start()
        summary = daemon.run(seconds=5.0, stop_event=stop)
        thread.join()
        holder.close()
        after = hip_roll_amplitude_rad(daemon.cycle)
    assert [a["operator"] for a in summary.advice] == ["ScaleSwing"]
    assert summary.advice[0]["sender_id"] == HOLDER
    assert summary.advice_rejected == 1 and summary.advice_refused == {"malformed": 1}
    for side in ("L", "R"):
        assert np.isclose(after[side], 0.5 * before[side], rtol=1e-6)
    saved = load_cycle(summary.advice[0]["cycle"])
    assert saved.provenance["advice"][-1]["operator"] == "ScaleSwing"
    assert np.allclose(saved.commands_rad, daemon.cycle.commands_rad)


def test_advice_needs_the_lease_holder_with_the_deadman_held(tmp_path, daemon_config, connect_teacher):
    stop = threading.Event()
    with RobotDaemon(daemon_config) as daemon:
        before = daemon.cycle.commands_rad.copy()
        teacher = connect_teacher()
        holder = HoldingTeacher(teacher, deadman=False)  # streams, never presses the deadman
        pub = teacher.declare_publisher(KEYS.command)

        def advise():
            time.sleep(0.6)
            pub.put(_advice(0, ScaleSwing(0.8)))               # nobody holds the lease
            time.sleep(0.1)
            stop.set()

        thread = threading.Thread(target=advise)
        thread.start()
        summary = daemon.run(seconds=5.0, stop_event=stop)
        thread.join()
        holder.close()
        assert np.array_equal(daemon.cycle.commands_rad, before)
    assert summary.advice == () and summary.advice_refused == {"not_lease_holder": 1}


def test_a_thousand_advice_commands_in_a_second_stay_bounded(tmp_path, daemon_config, connect_teacher):
    """The lease holder floods advice: the cycle stays inside its bounds, the loop keeps its rate,
    every refusal is counted, and a failing save is counted, not fatal."""
    rrd = tmp_path / "flood.rrd"
    (tmp_path / "flood.advised-1.npz").mkdir()  # the first save fails: a directory is in the way
    stop = threading.Event()
    sent = {"n": 0}
    ops = [ScaleSwing(1.5), ChangeFeetDistance(20.0), ChangeArms(0.25), ScaleSwing(0.5)]
    with RobotDaemon(daemon_config, record_path=rrd) as daemon:
        start_amp = hip_roll_amplitude_rad(daemon.cycle)
        teacher = connect_teacher()
        holder = HoldingTeacher(teacher)
        other = connect_teacher().declare_publisher(KEYS.command)
        pub = teacher.declare_publisher(KEYS.command)

        def flood():
            time.sleep(0.6)
            t0 = time.monotonic()
            for i in range(1000):
                pub.put(_advice(i, ops[i % len(ops)]))
                if i % 100 == 0:
                    pub.put(_advice(i, ops[i % len(ops)]))        # a re-sent command: a duplicate
                    other.put(_advice(i, ScaleSwing(0.9), sender=77))  # not the lease holder
                    sent["n"] += 2
                sent["n"] += 1
                time.sleep(max(0.0, t0 + (i + 1) / 1000 - time.monotonic()))
            sent["flood_s"] = time.monotonic() - t0
            time.sleep(0.3)
            stop.set()

        thread = threading.Thread(target=flood)
        thread.start()
        summary = daemon.run(seconds=8.0, stop_event=stop)
        thread.join()
        holder.close()
        gate = daemon.advice.gate
        end_amp = hip_roll_amplitude_rad(daemon.cycle)
    print(f"advice flood: {sent['n']} commands in {sent['flood_s']:.2f} s; applied {len(summary.advice)}; "
          f"refused {summary.advice_refused}; intake refused {summary.intake['commands_rejected']}; "
          f"overruns {summary.overruns}; tick work p99 {summary.to_json()['tick_work_ms']['p99']:.2f} ms; "
          f"totals swing x{gate.swing_scale:.3f} feet {gate.feet_distance_mm:+.1f} mm arms {gate.arm_angle_rad:+.2f} rad")
    assert sent["flood_s"] < 1.5
    applied = len(summary.advice)
    refused = summary.advice_refused
    # Another sender's commands stop at the intake (the lease), the holder's at the advice gate.
    assert summary.intake["commands_rejected"] == 10
    assert applied + sum(refused.values()) + 10 == sent["n"] == 1020
    assert refused["duplicate"] == 10
    # 200 ms between applied advice: about 5 in the flood's second, never more than 1 per 0.2 s.
    assert 1 <= applied <= 1 + int(sent["flood_s"] / 0.2) + 1
    assert refused["rate"] > 900
    # Every total stays inside [advice]'s ranges, and so does the walk it plays.
    cfg = daemon_config.advice
    assert cfg.swing_scale_min <= gate.swing_scale <= cfg.swing_scale_max
    assert cfg.feet_distance_min_mm <= gate.feet_distance_mm <= cfg.feet_distance_max_mm
    assert cfg.arm_angle_min_rad <= gate.arm_angle_rad <= cfg.arm_angle_max_rad
    for side in ("L", "R"):
        assert end_amp[side] <= cfg.swing_scale_max * start_amp[side] * (1 + 1e-6)
    assert summary.overruns == 0
    assert summary.advice_save_failures == 1 and "cycle" not in summary.advice[0]
    assert all("cycle" in a for a in summary.advice[1:])
