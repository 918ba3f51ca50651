import json
import time

import numpy as np

from robot_side.endpoints.protocol import SensorFrame
from sim_bridge.episodes import (
    WalkController,
    engine_stand_pose_rad,
    open_loop_controller,
    run_episode,
    summarize,
)
from sim_bridge.walk_engine.engine import EngineParams, ZmpWalkEngine
from tools.cli import main as mrmc


def test_engine_walks_forward_without_falling_when_uncertainty_is_off():
    result = run_episode(ZmpWalkEngine(EngineParams()), seed=0, uncertainty="none", max_seconds=8.0)
    assert not result.fell
    assert result.time_s == 8.0
    # About 7 s of walking at the planned ~9.6 cm/s.
    assert result.distance_m > 0.4


class _FrameSpy:
    """A controller that stands still and keeps what it was given."""

    def __init__(self) -> None:
        self.pose = engine_stand_pose_rad()
        self.seen: list[object] = []

    def command(self, frame: SensorFrame, tick: int) -> np.ndarray:
        self.seen.append(frame)
        return self.pose


def test_controllers_get_sensor_frames_only_and_standing_still_goes_nowhere():
    spy = _FrameSpy()
    assert isinstance(spy, WalkController)
    result = run_episode(spy, seed=1, uncertainty="none", max_seconds=1.0)
    assert len(spy.seen) == 50 and all(type(f) is SensorFrame for f in spy.seen)
    assert not result.fell and abs(result.distance_m) < 0.02


def test_walk_run_json_shape(capsys):
    rc = mrmc(["walk", "run", "--controller", "openloop", "--runs", "2", "--seed", "5",
               "--max-seconds", "1.5", "--uncertainty", "default", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"runs", "mean_distance_m", "max_distance_m", "fall_fraction"}
    assert [r["seed"] for r in out["runs"]] == [5, 6]
    for r in out["runs"]:
        assert set(r) == {"seed", "distance_m", "fell", "time_s"}
        assert isinstance(r["fell"], bool) and isinstance(r["distance_m"], float)
        assert 0 < r["time_s"] <= 1.5
    assert out["max_distance_m"] >= out["mean_distance_m"]
    assert 0.0 <= out["fall_fraction"] <= 1.0


def test_an_episode_says_where_its_wall_time_went_and_is_the_same_episode_without_it():
    # Two runs of one seed: the same episode (equal results, the same JSON) although their wall
    # times differ; each run's cost_s holds its build and its ticks, PyBullet's substeps included.
    first, second = (run_episode(ZmpWalkEngine(EngineParams()), seed=3, max_seconds=0.4) for _ in range(2))
    assert first == second and first.as_dict() == second.as_dict()
    assert "cost_s" not in first.as_dict()
    assert set(first.cost_s) == {"floor", "robot", "settle", "actuation", "physics", "sensors"}
    assert all(v >= 0.0 for v in first.cost_s.values())
    assert first.cost_s["physics"] > 0.0 and first.cost_s["settle"] > 0.0
    # 20 ticks of five substeps: the physics alone cannot take longer than the whole call.
    t0 = time.perf_counter()
    third = run_episode(ZmpWalkEngine(EngineParams()), seed=3, max_seconds=0.4)
    assert sum(third.cost_s.values()) <= time.perf_counter() - t0


def test_summary_of_known_results():
    from sim_bridge.episodes import EpisodeResult

    s = summarize([EpisodeResult(0, 1.0, True, 10.0), EpisodeResult(1, 3.0, False, 60.0)])
    assert s["mean_distance_m"] == 2.0 and s["max_distance_m"] == 3.0 and s["fall_fraction"] == 0.5


def test_playback_controller_blends_in_then_loops_the_cycle():
    from robot_side.walk.cycle import default_cycle_path, load_cycle

    cycle = load_cycle(default_cycle_path())
    start = engine_stand_pose_rad()
    ctrl = open_loop_controller(cycle, start_posture_rad=start, blend_ticks=10)
    out = [ctrl.command(None, k) for k in range(10 + 2 * cycle.length)]  # type: ignore[arg-type]
    np.testing.assert_allclose(out[9], cycle.commands_rad[0])
    np.testing.assert_allclose(out[10 : 10 + cycle.length], cycle.commands_rad)
    np.testing.assert_allclose(out[10 + cycle.length], cycle.commands_rad[0])
    assert np.abs(out[0] - start).max() < np.abs(cycle.commands_rad[0] - start).max()


def test_an_episode_that_does_not_observe_the_truth_walks_and_falls_the_same():
    """The cheap per-tick read (fall and distance only) ends the same walk at the same tick."""
    from robot_side.walk.cycle import default_cycle_path, load_cycle

    cycle = load_cycle(default_cycle_path())
    runs = {}
    for observe_truth in (True, False):
        seen: list[tuple[int, object]] = []
        res = run_episode(open_loop_controller(cycle, start_posture_rad=engine_stand_pose_rad()), seed=0,
                          uncertainty="servo", max_seconds=14.0, observe_truth=observe_truth,
                          observer=lambda tick, frame, command, truth: seen.append((tick, truth)))
        runs[observe_truth] = (res, seen)
    (full, seen_full), (cheap, seen_cheap) = runs[True], runs[False]
    assert full == cheap and full.fell  # a walk that falls: the fall is found at the same tick
    assert [t for t, _ in seen_full] == [t for t, _ in seen_cheap]
    assert all(truth is None for _, truth in seen_cheap)
    assert seen_full[-1][1].fallen and seen_full[-1][1].distance_walked_m == full.distance_m


def test_walk_progress_is_the_ground_truths_fall_and_distance():
    from sim_bridge.sim_endpoint import SimNaoEndpoint

    with SimNaoEndpoint(seed=2, uncertainty="default", initial_joint_positions_rad=engine_stand_pose_rad()) as ep:
        pose = engine_stand_pose_rad()
        for tick in range(60):
            pose = pose + 0.01  # a slow lean: the torso moves and tilts
            ep.command_joints(pose)
            ep.step_tick()
            truth = ep.ground_truth()
            assert ep.walk_progress() == (truth.fallen, truth.distance_walked_m)
