"""The teaching harness (tools.experiments.teaching_episode): the daemon's walk controller with the scripted teacher."""

from __future__ import annotations

import numpy as np

from robot_side.walk.controller import MCWalkController
from robot_side.walk.cycle import default_cycle_path, load_cycle
from teleop.teachers.walk_teacher import WalkTeacher, WalkTeacherConfig
from tools.experiments.teaching_episode import TeachingController, run_teaching_session

TICK = 0.02


def test_in_process_teaching_episode_records_helpful_corrections():
    cycle = load_cycle(default_cycle_path())
    cfg = WalkTeacherConfig(tremor_rad=0.0, lapse_rate_hz=0.0)
    res = run_teaching_session(cycle, seed=101, config=cfg, max_seconds=8.0)
    lg = res.log
    assert len(lg) == int(round(res.time_s / TICK))
    on = lg.intervening
    assert on.sum() > 20
    assert np.all(np.isnan(lg.received[~on]))
    assert np.all(lg.applied[~on] == 0)
    rec = lg.received[on]
    assert np.abs(rec).max() > 1e-3
    assert np.abs(rec).max() <= cfg.full_scale + 1e-12
    # Helpful signs: the roll correction follows the torso roll the teacher saw ~250 ms before
    # (AngleX ~ roll), the pitch correction opposes the pitch error.
    lag = int(round(cfg.reaction_delay_s / TICK))
    idx = np.flatnonzero(on)
    idx = idx[idx >= lag]
    angle_x = lg.sensor("AngleX")[idx - lag]
    angle_y = lg.sensor("AngleY")[idx - lag] - cfg.normal_pitch_rad
    big_roll = np.abs(angle_x) > cfg.intervene_roll_rad
    assert big_roll.sum() > 5
    agree_roll = np.mean(np.sign(lg.received[idx, 0][big_roll]) == np.sign(angle_x[big_roll]))
    assert agree_roll > 0.7
    big_pitch = np.abs(angle_y) > cfg.intervene_pitch_rad
    if big_pitch.sum() > 5:
        agree_pitch = np.mean(np.sign(lg.received[idx, 1][big_pitch]) == -np.sign(angle_y[big_pitch]))
        assert agree_pitch > 0.7


def test_the_teaching_controller_is_the_walk_controller_with_the_teachers_newest_correction():
    """What the session records as applied is what the walk controller applied, one tick after
    the teacher said it (the teacher answers after the step), only while the deadman is held."""
    from robot_side.endpoints.standin import standing_posture
    from robot_side.walk.cycle import standing_cycle
    from sim_bridge.episodes import run_episode

    cycle = standing_cycle()
    cfg = WalkTeacherConfig(tremor_rad=0.0, lapse_rate_hz=0.0, space="task")
    ctl = TeachingController(cycle, WalkTeacher(cfg), start_posture_rad=standing_posture(), blend_ticks=10,
                             max_abs=0.002)
    assert isinstance(ctl.controller, MCWalkController) and ctl.controller.teacher_space == "task"
    seen: list[tuple[np.ndarray, bool]] = []

    def observer(tick, frame, command, truth):
        ctl.observe(tick, frame, command, truth)
        seen.append(ctl._latest)

    run_episode(ctl, seed=5, uncertainty="pushes", max_seconds=4.0, initial_posture_rad=standing_posture(),
                observer=observer)
    log = ctl.session_log("test")
    for k in range(11, len(log)):
        corr, deadman = seen[k - 1]
        assert log.intervening[k] == deadman
        expected = np.clip(corr, -0.002, 0.002) if deadman else np.zeros(4)
        np.testing.assert_array_equal(log.applied[k], expected)
    assert not log.applied[:10].any() and (log.phase[:10] == -1).all()
    assert log.intervening[11:].sum() > 10 and np.abs(log.applied).max() == 0.002  # corrected, and bounded
