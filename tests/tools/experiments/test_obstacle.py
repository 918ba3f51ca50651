"""``mrmc experiment obstacle`` at a tiny size: one JSON object with figure 7.4's and table 6.1's keys."""

import json

from tools.cli import main as cli_main

MODES = {"low_m", "low_mc", "med_m", "med_mc", "high_m", "high_mc", "mrte", "mrmc"}


TINY = ["experiment", "obstacle", "--trials", "1", "--train-trials", "1", "--uncertainty", "none", "--json"]
# What must be identical wherever the trials run (timings are not).
OUTCOMES = ("success", "success_by_level", "success_ci95", "actions", "failures", "time_s_successful", "comparisons",
            "table_6_1", "mrmc_low_resolution_share")


def _run(args, capsys):
    rc = cli_main(args)
    assert rc == 0
    return json.loads(capsys.readouterr().out)  # exactly one JSON object on stdout


def test_experiment_obstacle_json_shape(tmp_path, capsys):
    result = _run([*TINY, "--out", str(tmp_path)], capsys)
    assert set(result["success"]) == MODES and set(result["actions"]) == MODES
    assert all(0.0 <= v <= 1.0 for v in result["success"].values())
    assert set(result["actions"]["mrmc"]) == {f"{lv}_{src}" for lv in ("low", "medium", "high")
                                              for src in ("model", "correction")}
    assert result["actions"]["low_m"]["medium_model"] == 0.0 and result["actions"]["high_m"]["low_model"] == 0.0
    assert {"low", "medium", "high"} <= set(result["cost_us"]) and result["cost_us"]["low"] > 0
    assert set(result["table_6_1"]) == {"low_m", "high_m", "mrmc"}
    assert set(result["table_6_1"]["mrmc"]) == {"empty", "one_centre", "three_circle"}
    assert result["settings"]["trials_per_mode"] == 4
    assert (tmp_path / "results.json").exists()
    assert (tmp_path / "figure_7_4.png").stat().st_size > 1000
    assert (tmp_path / "databases" / "mrmc" / "elaborations.mrmcdemo").exists()


def test_experiment_obstacle_rejects_a_bad_level(tmp_path):
    assert cli_main(["experiment", "obstacle", "--uncertainty", "extreme", "--out", str(tmp_path)]) == 2


def test_training_cycles_through_the_uncertainty_levels_with_all():
    from tools.experiments.obstacle import LEVELS_ALL, _training_level

    assert [_training_level("all", i) for i in range(6)] == list(LEVELS_ALL) + [LEVELS_ALL[0]]
    assert {_training_level("medium", i) for i in range(6)} == {"medium"}


def test_the_teachers_field_view_is_the_noiseless_perception_from_a_pose():
    import numpy as np

    from robot_side.link.field_geometry import Obstacle, Pose2D
    from sim_bridge.field.world import FieldWorld
    from tools.experiments.obstacle import field_view

    pose = Pose2D(-1.0, 0.4, 0.3)
    with FieldWorld(seed=2, uncertainty="none", obstacles=(Obstacle(0.0, 0.0),), robot_pose=pose) as w:
        seen = w.perceive().free_space
        view = field_view(w)(pose)
        assert np.allclose(view.free_space.distances_m, seen.distances_m)
        assert np.array_equal(view.free_space.goal_flags, seen.goal_flags)
        assert view.believed_pose == pose
        # Looking from elsewhere moves nothing in the world.
        field_view(w)(Pose2D(1.0, -1.0, 0.0))
        assert w.truth().robot_pose == pose


def test_a_local_dask_cluster_gives_the_same_tables_as_this_process(tmp_path, capsys):
    here = _run([*TINY, "--no-plots", "--out", str(tmp_path / "here")], capsys)
    cluster = _run([*TINY, "--no-plots", "--cluster", "local:2", "--out", str(tmp_path / "cluster")], capsys)
    for key in OUTCOMES:
        assert cluster[key] == here[key], key
    assert {k: v["databases"] for k, v in cluster["training"].items()} == \
        {k: v["databases"] for k, v in here["training"].items()}
    assert sum(here["actions"]["mrmc"].values()) > 0  # trials really ran
