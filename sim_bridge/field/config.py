"""A field setup (obstacles, start poses, uncertainty) as a frozen config loaded from TOML::

    seed = 1
    uncertainty = "low"          # none | low | medium | moderate | heavy
    random_obstacles = 0         # more standing robots at random (seeded)
    border_walls = true

    [robot]                      # the true start pose
    x_m = -2.5
    y_m = 0.0
    theta_rad = 0.0

    [ball]
    x_m = 0.0
    y_m = 0.0

    [[obstacles]]                # any number
    x_m = 0.5
    y_m = 0.0
    size_x_m = 0.3               # optional, default 0.3 (a standing robot)
    size_y_m = 0.3
    kind = "robot"               # robot | box

Loading validates everything; a :class:`FieldConfigError` names the file, the key and what
is allowed.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robot_side.task_wire import Obstacle, Pose2D
from sim_bridge.field.uncertainty_levels import UNCERTAINTY_LEVEL_NAMES
from sim_bridge.field.world import CARPET_HALF_LENGTH_M, CARPET_HALF_WIDTH_M, FieldWorld

OBSTACLE_KINDS = ("robot", "box")
MAX_RANDOM_OBSTACLES = 12
_SIZE_RANGE_M = (0.05, 2.0)
_TOP_KEYS = ("seed", "uncertainty", "random_obstacles", "border_walls", "robot", "ball", "obstacles")


class FieldConfigError(ValueError):
    """A field setup that cannot be used; the message names the file, the key and what is allowed."""

    def __init__(self, file: str, key: str, problem: str, allowed: str) -> None:
        super().__init__(f"{file}: {key}: {problem}; allowed: {allowed}")
        self.file, self.key, self.allowed = file, key, allowed


@dataclass(frozen=True)
class FieldConfig:
    """A validated field setup.

    Attributes:
        seed: seeds every random draw of the world.
        uncertainty: a level name of thesis 7.3.
        robot_pose: the robot's true start pose.
        ball_xy_m: the ball's start position.
        obstacles: obstacles placed by configuration.
        random_obstacles: how many more are placed at random.
        border_walls: walls at the carpet edge.
    """

    seed: int = 0
    uncertainty: str = "none"
    robot_pose: Pose2D = Pose2D(-2.5, 0.0, 0.0)
    ball_xy_m: tuple[float, float] = (0.0, 0.0)
    obstacles: tuple[Obstacle, ...] = ()
    random_obstacles: int = 0
    border_walls: bool = True

    def make_world(self, **overrides: Any) -> FieldWorld:
        """A FieldWorld built from this setup; keyword overrides win (e.g. seed=)."""
        kwargs: dict[str, Any] = {
            "seed": self.seed,
            "uncertainty": self.uncertainty,
            "robot_pose": self.robot_pose,
            "ball_xy_m": self.ball_xy_m,
            "obstacles": self.obstacles,
            "random_obstacles": self.random_obstacles,
            "border_walls": self.border_walls,
        }
        kwargs.update(overrides)
        return FieldWorld(**kwargs)


def _number(file: str, key: str, value: Any, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise FieldConfigError(file, key, f"{value!r} is not a number", f"[{lo}, {hi}]")
    if not lo <= value <= hi:
        raise FieldConfigError(file, key, f"{value} out of range", f"[{lo}, {hi}]")
    return float(value)


def _table(file: str, key: str, value: Any, allowed: tuple[str, ...]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise FieldConfigError(file, key, "not a table", f"a table with keys {', '.join(allowed)}")
    for k in value:
        if k not in allowed:
            raise FieldConfigError(file, f"{key}.{k}", "unknown key", ", ".join(allowed))
    return value


def parse_field_config(data: dict[str, Any], *, file: str = "<field config>") -> FieldConfig:
    """Validate a parsed TOML document as a :class:`FieldConfig`."""
    for k in data:
        if k not in _TOP_KEYS:
            raise FieldConfigError(file, k, "unknown key", ", ".join(_TOP_KEYS))
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise FieldConfigError(file, "seed", f"{seed!r} is not a non-negative integer", "0, 1, 2, ...")
    uncertainty = data.get("uncertainty", "none")
    if uncertainty not in UNCERTAINTY_LEVEL_NAMES:
        raise FieldConfigError(file, "uncertainty", f"{uncertainty!r} unknown", ", ".join(UNCERTAINTY_LEVEL_NAMES))
    n_random = data.get("random_obstacles", 0)
    if isinstance(n_random, bool) or not isinstance(n_random, int) or not 0 <= n_random <= MAX_RANDOM_OBSTACLES:
        raise FieldConfigError(file, "random_obstacles", f"{n_random!r} invalid", f"an integer in [0, {MAX_RANDOM_OBSTACLES}]")
    walls = data.get("border_walls", True)
    if not isinstance(walls, bool):
        raise FieldConfigError(file, "border_walls", f"{walls!r} is not a boolean", "true, false")
    lx, ly = CARPET_HALF_LENGTH_M, CARPET_HALF_WIDTH_M
    r = _table(file, "robot", data.get("robot", {}), ("x_m", "y_m", "theta_rad"))
    robot = Pose2D(
        _number(file, "robot.x_m", r.get("x_m", -2.5), -lx, lx),
        _number(file, "robot.y_m", r.get("y_m", 0.0), -ly, ly),
        _number(file, "robot.theta_rad", r.get("theta_rad", 0.0), -2 * math.pi, 2 * math.pi),
    )
    b = _table(file, "ball", data.get("ball", {}), ("x_m", "y_m"))
    ball = (_number(file, "ball.x_m", b.get("x_m", 0.0), -lx, lx), _number(file, "ball.y_m", b.get("y_m", 0.0), -ly, ly))
    raw = data.get("obstacles", [])
    if not isinstance(raw, list):
        raise FieldConfigError(file, "obstacles", "not an array of tables", "[[obstacles]] tables")
    obstacles = []
    for i, t in enumerate(raw):
        where = f"obstacles[{i}]"
        t = _table(file, where, t, ("x_m", "y_m", "size_x_m", "size_y_m", "kind"))
        for k in ("x_m", "y_m"):
            if k not in t:
                raise FieldConfigError(file, f"{where}.{k}", "missing", "a number in metres")
        kind = t.get("kind", "robot")
        if kind not in OBSTACLE_KINDS:
            raise FieldConfigError(file, f"{where}.kind", f"{kind!r} unknown", ", ".join(OBSTACLE_KINDS))
        obstacles.append(
            Obstacle(
                _number(file, f"{where}.x_m", t["x_m"], -lx, lx),
                _number(file, f"{where}.y_m", t["y_m"], -ly, ly),
                _number(file, f"{where}.size_x_m", t.get("size_x_m", 0.3), *_SIZE_RANGE_M),
                _number(file, f"{where}.size_y_m", t.get("size_y_m", 0.3), *_SIZE_RANGE_M),
                kind,
            )
        )
    return FieldConfig(seed, uncertainty, robot, ball, tuple(obstacles), n_random, walls)


def load_field_config(path: str | Path) -> FieldConfig:
    """Load and validate a field setup TOML file."""
    file = str(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise FieldConfigError(file, "(file)", "file not found", "an existing .toml file") from None
    except tomllib.TOMLDecodeError as exc:
        raise FieldConfigError(file, "(syntax)", f"not valid TOML ({exc})", "TOML 1.0") from None
    return parse_field_config(data, file=file)
