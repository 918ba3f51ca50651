"""Field setups from TOML: a valid file builds the world it describes; errors name file and key."""

import pytest

from robot_side.task_wire import Obstacle, Pose2D
from sim_bridge.field.config import FieldConfigError, load_field_config

VALID = """
seed = 4
uncertainty = "medium"
random_obstacles = 1
[robot]
x_m = -2.0
y_m = 0.5
theta_rad = 0.1
[ball]
x_m = -1.0
y_m = 0.2
[[obstacles]]
x_m = 0.5
y_m = 0.0
[[obstacles]]
x_m = 1.5
y_m = -1.0
size_x_m = 0.6
size_y_m = 0.2
kind = "box"
"""


def test_valid_setup_builds_its_world(tmp_path):
    f = tmp_path / "case.toml"
    f.write_text(VALID)
    cfg = load_field_config(f)
    assert cfg.robot_pose == Pose2D(-2.0, 0.5, 0.1)
    assert cfg.obstacles == (Obstacle(0.5, 0.0), Obstacle(1.5, -1.0, 0.6, 0.2, "box"))
    with cfg.make_world() as w:
        t = w.truth()
        assert t.robot_pose == cfg.robot_pose and t.ball_xy_m == (-1.0, 0.2)
        assert len(t.obstacles) == 3 and t.obstacles[:2] == cfg.obstacles
        assert w.level.name == "medium" and w.seed == 4
    with cfg.make_world(seed=5) as w5:
        assert w5.seed == 5


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ('uncertainty = "extreme"', "uncertainty"),
        ("colour = 1", "colour"),
        ("[robot]\nx_m = 9.0", "robot.x_m"),
        ("[[obstacles]]\nx_m = 0.0", "obstacles[0].y_m"),
        ('[[obstacles]]\nx_m = 0.0\ny_m = 0.0\nkind = "tree"', "obstacles[0].kind"),
        ("random_obstacles = -1", "random_obstacles"),
        ("seed = ", "(syntax)"),
    ],
)
def test_errors_name_the_file_and_the_key(tmp_path, text, key):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(FieldConfigError) as exc:
        load_field_config(f)
    assert exc.value.key == key
    assert str(f) in str(exc.value) and "allowed" in str(exc.value)
