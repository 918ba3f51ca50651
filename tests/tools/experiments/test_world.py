"""`mrmc experiment world` at a tiny size, and its growth rule on known series."""

from __future__ import annotations

import io
import json
from contextlib import redirect_stdout

import numpy as np
import pytest

from tools.cli import main as mrmc
from tools.experiments.world import (
    ACC_COLUMNS,
    ANGLE_COLUMNS,
    checks,
    cross_validated_r2,
    fall_direction,
    grows,
    passes,
    per_cycle,
    plane_tilt_per_cycle,
    phase_of,
    table_text,
)


def test_growth_needs_three_rising_cycles_and_a_real_rise():
    assert grows(np.array([0.08, 0.08, 0.09, 0.11, 0.14]))
    assert not grows(np.array([0.08, 0.08, 0.08, 0.08, 0.30][:-1]))  # flat: a cliff comes without warning
    assert not grows(np.array([0.08, 0.12, 0.10, 0.14]))  # not rising every cycle
    assert not grows(np.array([0.1, 0.2]))


def test_cycles_are_cut_at_phase_zero_after_the_blend():
    phases = phase_of(50 + 3 * 10 + 4, 10, 50)
    assert np.all(phases[:50] == -1) and phases[50] == 0
    values = np.arange(len(phases), dtype=float)
    assert per_cycle(values, phases, np.ptp).tolist() == [9.0, 9.0, 9.0]  # the 4 ticks after: not complete


def test_tiny_world_checks_print_every_check_and_write_the_plot(tmp_path):
    out = tmp_path / "world"
    buf = io.StringIO()
    with redirect_stdout(buf):
        rc = mrmc(["experiment", "world", "--seeds", "2", "--cold-seeds", "1", "--engine-seeds", "1",
                   "--max-seconds", "3", "--workers", "1", "--out", str(out), "--json"])
    assert rc == 0
    result = json.loads(buf.getvalue())
    names = {"gradual_fraction", "distance_mean_m", "distance_cv", "max_over_mean", "min_distance_m", "capped_runs",
             "engine_over_open_loop", "behind_start", "gate_early_fraction", "gate_open_first_10s"}
    assert names <= set(result["checks"])
    assert all(isinstance(result["checks"][n]["pass"], bool) for n in names)
    # 3 s walks never fall: both are at the cap, which the check counts against the world.
    assert result["checks"]["capped_runs"]["value"] == 2 and not result["checks"]["capped_runs"]["pass"]
    assert (out / "world_checks.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert result["checks"]["fall_directions"] == {"sideways": 0, "backwards": 0, "forwards": 0}  # no falls


def test_a_fall_is_named_by_its_larger_tilt_and_counted():
    assert fall_direction(-0.9, -0.2) == "sideways" and fall_direction(0.3, -0.88) == "backwards"
    assert fall_direction(0.1, 0.8) == "forwards"
    rng = np.random.default_rng(0)

    def walk(seed, roll_end, pitch_end, fell=True):
        n = 50 + 52 * 6
        roll = 0.05 * np.sin(np.arange(n) * 2 * np.pi / 52)
        pitch = np.full(n, -0.03)
        roll[-1], pitch[-1] = roll_end, pitch_end
        return {"seed": seed, "distance_m": 1.0 + seed, "fell": fell, "capped": not fell, "acc": rng.normal(size=(n, 2)),
                "roll": roll, "pitch": pitch, "cycle_length": 52, "blend_ticks": 50, "warmth_k": float(seed),
                "battery": 1.0, "carpet_npm": 1e4}

    walks = [walk(0, 0.2, -0.9), walk(1, -0.8, 0.1), walk(2, 0.1, -0.85), walk(3, 0.0, -0.03, fell=False)]
    report = checks(walks, [], walks[:2], 60.0)
    assert report["checks"]["fall_directions"] == {"sideways": 1, "backwards": 2, "forwards": 0}
    assert [p.get("fall_direction") for p in report["per_walk"]] == ["backwards", "sideways", "backwards", None]


def test_the_regression_check_explains_corrections_that_follow_the_accelerometer_and_not_noise():
    rng = np.random.default_rng(1)
    sessions = []
    for _ in range(4):
        n = 400
        sensors = rng.normal(0, 1, (n, 7))
        phase = rng.integers(0, 52, n)
        gain = np.where(phase < 26, 0.01, -0.02)  # a different answer in each half of the cycle
        received = np.column_stack([gain * sensors[:, 1], np.zeros(n), 0.5 * gain * sensors[:, 0], np.zeros(n)])
        received += rng.normal(0, 0.001, received.shape)
        sessions.append({"phase": phase, "sensors": sensors, "received": received, "cycle_length": 52})
    assert cross_validated_r2(sessions, ACC_COLUMNS) > 0.9
    assert cross_validated_r2(sessions, ANGLE_COLUMNS) < 0.1


def test_the_warm_matched_band_walks_start_as_warm_as_the_checked_walks_and_cold_ones_do_not():
    from dataclasses import replace

    import pytest

    from sim_bridge.walk_uncertainty import STANCE_SAG_UNCERTAINTY
    from tools.experiments.world import COLD_SECONDS, band_jobs

    world = replace(STANCE_SAG_UNCERTAINTY, robot_seed=0)
    warm = band_jobs(world, "warm-matched", robots=[1, 2], first_seed=10, per_robot=3)
    cold = band_jobs(world, "cold", robots=[1, 2], first_seed=10, per_robot=3)
    assert [j.world.initial_warmth_max_k for j in warm] == [world.initial_warmth_max_k] * 6
    assert [j.world.initial_warmth_max_k for j in cold] == [0.0] * 6
    # Everything else is the checked world, per robot, on seeds of their own, for the first 10 s.
    assert all(replace(j.world, initial_warmth_max_k=world.initial_warmth_max_k) == replace(world, robot_seed=j.world.robot_seed)
               for j in cold)
    assert [j.world.robot_seed for j in warm] == [1, 1, 1, 2, 2, 2]
    assert [j.seed for j in warm] == [5010, 5011, 5012] * 2 and {j.max_seconds for j in warm} == {COLD_SECONDS}
    with pytest.raises(ValueError, match="band"):
        band_jobs(world, "hot", robots=[1], first_seed=0, per_robot=1)


def test_tiny_world_checks_name_the_band_walks(tmp_path):
    buf = io.StringIO()
    with redirect_stdout(buf):
        rc = mrmc(["experiment", "world", "--uncertainty", "stance_sag", "--band", "warm-matched", "--seeds", "2",
                   "--cold-seeds", "1", "--engine-seeds", "0", "--max-seconds", "2", "--workers", "1",
                   "--out", str(tmp_path / "w"), "--json"])
    assert rc == 0
    result = json.loads(buf.getvalue())
    assert result["band_walks"] == "warm-matched"
    assert result["world"]["carpet_stiffness_max_npm"] == 1.2e4


def test_a_negative_pitch_at_the_fall_is_the_torso_going_back():
    """The sign behind "backwards": a stance_sag open-loop fall (robot 1, seed 0: ~20 s simulated, ~3 s
    here) ends with pitch < 0 while the torso moves against its heading in its last second."""
    from dataclasses import replace

    from robot_side.walk.cycle import default_cycle_path, load_cycle
    from sim_bridge.episodes import make_controller, run_episode
    from sim_bridge.walk_uncertainty import resolve_uncertainty

    rows = []
    world = replace(resolve_uncertainty("stance_sag"), robot_seed=1)
    res = run_episode(make_controller("openloop", cycle=load_cycle(default_cycle_path())), seed=0, uncertainty=world,
                      max_seconds=60.0, observer=lambda tick, frame, command, truth:
                      rows.append((*truth.base_position_m[:2], *truth.base_rpy_rad)))
    a = np.array(rows)
    assert res.fell
    roll, pitch, yaw = a[-1, 2:]
    heading = np.array([np.cos(yaw), np.sin(yaw)])
    moved_m = float((a[-1, :2] - a[-50, :2]) @ heading)
    assert fall_direction(roll, pitch) == "backwards" and pitch < 0 and moved_m < -0.02


def test_late_sway_reports_a_walk_that_rocks_to_the_cap_and_walks_backwards():
    rng = np.random.default_rng(2)

    def walk(seed, sway_rad, distance_m):
        n = 50 + 52 * 8
        roll = 0.5 * sway_rad * np.sin(np.arange(n) * 2 * np.pi / 52)
        return {"seed": seed, "distance_m": distance_m, "fell": False, "capped": True, "acc": rng.normal(size=(n, 2)),
                "roll": roll, "pitch": np.full(n, -0.03), "cycle_length": 52, "blend_ticks": 50,
                "warmth_k": float(seed), "battery": 1.0, "carpet_npm": 1e4}

    walks = [walk(0, 0.08, 3.1), walk(1, 0.40, -0.4), walk(2, 0.10, 2.9)]
    report = checks(walks, [], walks[:1], 60.0)
    sway = report["checks"]["late_sway"]
    assert sway["median_rad"] == pytest.approx(0.10, abs=0.005) and sway["max_rad"] == pytest.approx(0.40, abs=0.01)
    assert sway["walked_backwards"] == 1
    assert [round(p["late_sway_rad"], 2) for p in report["per_walk"]] == [0.08, 0.40, 0.10]
    assert "1 walks end behind their start" in table_text(report)


def test_the_checks_play_a_cycle_captured_on_the_checked_robot(tmp_path):
    cycle = tmp_path / "sag_r1.npz"
    world = '{"level": "stance_sag", "robot_seed": 1}'
    assert mrmc(["walk", "capture", "--walks", "1", "--seconds", "5", "--skip-cycles", "1", "--uncertainty", world,
                 "-o", str(cycle)]) == 0
    buf = io.StringIO()
    with redirect_stdout(buf):
        rc = mrmc(["experiment", "world", "--seeds", "2", "--cold-seeds", "1", "--engine-seeds", "0", "--max-seconds", "3",
                   "--workers", "1", "--uncertainty", world, "--cycle", str(cycle), "--out", str(tmp_path / "w"), "--json"])
    assert rc == 0
    report = json.loads(buf.getvalue())
    assert report["cycle"]["path"] == str(cycle) and "stance_sag" in report["cycle"]["made_by"]
    assert report["walks"] == 2


def test_a_bad_cycle_or_world_is_refused_before_any_walk(tmp_path):
    (tmp_path / "junk.npz").write_bytes(b"not a cycle")
    assert mrmc(["experiment", "world", "--cycle", str(tmp_path / "junk.npz"), "--out", str(tmp_path / "w")]) == 2
    assert mrmc(["experiment", "world", "--cycle", str(tmp_path / "none.npz"), "--out", str(tmp_path / "w")]) == 2
    assert mrmc(["walk", "capture", "--uncertainty", '{"level": "servo", "no_such_key": 1}',
                 "-o", str(tmp_path / "c.npz")]) == 2
    assert not (tmp_path / "c.npz").exists()


def test_a_sweep_maps_how_the_walks_end_across_one_world_number(tmp_path):
    out = tmp_path / "map"
    buf = io.StringIO()
    world = '{"level": "stance_sag", "robot_seed": 1, "stiffness_loss_per_k": 0}'
    with redirect_stdout(buf):
        rc = mrmc(["experiment", "world", "--seeds", "2", "--cold-seeds", "1", "--engine-seeds", "0",
                   "--max-seconds", "4", "--workers", "1", "--uncertainty", world,
                   "--sweep", "roll_compliance_factor=1,9", "--out", str(out), "--json"])
    assert rc == 0
    result = json.loads(buf.getvalue())
    soft, rated = result["rows"][1], result["rows"][0]
    assert [r["roll_compliance_factor"] for r in result["rows"]] == [1.0, 9.0]
    # As rated the open loop walks on; at 9 x the roll servos' compliance it goes over sideways at once.
    assert rated["falls"] == 0 and rated["capped"] == 2 and rated["distance_mean_m"] > 0.2
    assert soft["sideways"] >= 1 and soft["falls"] == soft["sideways"] + soft["backwards"] + soft["forwards"]
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "roll_compliance_factor=9" / "world_checks.json").exists()
    assert json.loads((out / "sweep.json").read_text())["rows"] == result["rows"]


def test_a_sweep_of_an_unknown_field_or_a_bad_value_is_refused_before_any_walk(tmp_path):
    for bad in ("no_such_field=1,2", "roll_compliance_factor=1", "roll_compliance_factor=1,x",
                "roll_compliance_factor=1,-2", "roll_compliance_factor"):
        assert mrmc(["experiment", "world", "--sweep", bad, "--out", str(tmp_path / "w")]) == 2, bad
    assert not (tmp_path / "w").exists()


def test_one_ctrl_c_stops_a_sweep_with_the_values_done_so_far(tmp_path, ctrl_c):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "map"
    cmd = [sys.executable, "-m", "tools.cli", "experiment", "world", "--seeds", "2", "--cold-seeds", "1",
           "--engine-seeds", "0", "--max-seconds", "20", "--workers", "1", "--sweep", "roll_compliance_factor=1,1.5",
           "--uncertainty", '{"level": "stance_sag", "stiffness_loss_per_k": 0}', "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        first = out / "roll_compliance_factor=1" / "world_checks.json"
        deadline = time.monotonic() + 180
        while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(1.0)  # into the second value's walks (each takes seconds)
        assert proc.poll() is None, proc.communicate()[1]
        stdout, stderr, exit_s = ctrl_c(proc)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, stderr
    assert exit_s < 2.0, f"exit took {exit_s:.2f} s"
    assert "Traceback" not in stderr, stderr
    assert "INTERRUPTED" in stdout and "roll_compliance_factor" in stdout
    partial = json.loads((out / "partial_results.json").read_text())
    assert [r["roll_compliance_factor"] for r in partial["rows"]] == [1.0]
    assert partial["rows"][0]["walks"] == 2


def test_the_gradual_check_follows_the_tilt_in_the_plane_of_the_fall_from_the_first_cycles():
    phases = phase_of(50 + 12 * 10, 10, 50)
    pitch = np.full(len(phases), -0.05)  # a steady backward lean is the baseline, not a growth
    for k, amp in enumerate([0.01] * 8 + [0.02, 0.04, 0.07, 0.11]):
        pitch[50 + 10 * k: 60 + 10 * k] += amp * np.sin(np.linspace(0, np.pi, 10))
    tilt = plane_tilt_per_cycle(pitch, phases)
    assert len(tilt) == 11 and grows(tilt)  # the 12th cycle is not complete
    steady = np.full(len(phases), -0.05)
    for k in range(12):
        steady[50 + 10 * k: 60 + 10 * k] += 0.01 * np.sin(np.linspace(0, np.pi, 10))
    assert not grows(plane_tilt_per_cycle(steady, phases))  # a steady sway on a steady lean


def test_the_stopping_rule_counts_passing_checks_per_robot():
    ok, bad = {"pass": True, "value": 1.0}, {"pass": False, "value": 0.0}
    per_robot = {1: {"distance_cv": ok, "gradual_fraction": bad, "r2_acc": {"pass": None, "value": 0.1}},
                 2: {"distance_cv": ok, "gradual_fraction": ok}}
    assert passes(per_robot) == 3
