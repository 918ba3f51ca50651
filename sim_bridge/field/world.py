"""The simulated SPL soccer field of thesis appendix A and 7.1, in PyBullet DIRECT.

What is simulated and how (chosen for speed: thousands of decisions per experiment):

- **Geometry** (field frame of :mod:`robot_side.task_wire`): a 6 x 4 m field inside a
  7.4 x 5.4 m carpet, goals 1.4 m wide (inner post to inner post) at x = +-3 m with 0.1 m
  square posts, a 0.4 m deep goal frame, and low walls at the carpet edge. Field lines are
  visual only (the thesis filters them out; their confusion is part of the free-space noise).
- **Obstacles**: axis-aligned 0.5 m tall boxes; a standing robot is a 0.3 x 0.3 m box. All
  of them, the goal frame and the carpet walls are PyBullet bodies, so the laser that
  stands in for the Visual Sonar (7.1) sees them: "anything non-green is an obstacle"
  (5.3). The ball is not (the rays are cast 0.1 m above the floor, over the ball).
- **The robot** (7.1): a holonomic base, no faster than ``MAX_SPEED_MPS`` and
  ``MAX_TURN_RADPS``, moved kinematically per motion command (a visual-only PyBullet box
  placed with resetBasePositionAndOrientation; never stepped at 240 Hz). A motion is
  checked against every obstacle, goal part and wall by sampling its path every centimetre
  with a robot disc of radius ``ROBOT_RADIUS_M``; on contact the robot stops there, the
  bump costs ``BUMP_TIME_S`` and ``collided`` is set (sticky until
  :meth:`FieldWorld.clear_events`). The ball is no obstacle to the robot.
- **The ball**: a sphere of radius 0.0325 m rolling with constant deceleration
  ``BALL_DECELERATION_MPS2`` (so a kick's distance is exactly controllable), bouncing off
  obstacles and posts with restitution ``BALL_RESTITUTION``, integrated at 20 ms steps. It
  stops at the point where it leaves the field (``ball_out``) or 0.1 m behind the goal line
  inside a goal.
- **Belief**: the robot's believed pose is replaced at every :meth:`FieldWorld.perceive`
  (truth plus self-position noise) and moved by odometry (the *commanded* displacement) in
  between, so motion noise and localisation error both reach the plans of ``walk_to``.

Time is simulated: every motion, scan or kick adds its duration to ``time_s``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as p

from robot_side.task_wire import (
    FIELD_LENGTH_M,
    FIELD_WIDTH_M,
    GOAL_WIDTH_M,
    MAX_FREE_DISTANCE_M,
    MAX_SPEED_MPS,
    N_SLOTS,
    OPPONENT_GOAL_X_M,
    OWN_GOAL_X_M,
    SLOT_CENTRES_RAD,
    SLOT_WIDTH_RAD,
    FieldTruth,
    FreeSpace,
    Obstacle,
    Perception,
    Pose2D,
    goal_distance_m,
    goal_flags,
    wrap_angle,
)
from sim_bridge.field.uncertainty_levels import (
    UncertaintyLevel,
    noisy_displacement,
    noisy_free_space,
    noisy_pose,
    uncertainty_level,
)

# --- geometry -------------------------------------------------------------------------------
CARPET_MARGIN_M = 0.7  # green carpet beyond the field lines (SPL 2009)
CARPET_HALF_LENGTH_M = FIELD_LENGTH_M / 2 + CARPET_MARGIN_M
CARPET_HALF_WIDTH_M = FIELD_WIDTH_M / 2 + CARPET_MARGIN_M
GOAL_POST_SIZE_M = 0.10
GOAL_DEPTH_M = 0.40
GOAL_HEIGHT_M = 0.80
WALL_THICKNESS_M = 0.05
WALL_HEIGHT_M = 0.30
OBSTACLE_HEIGHT_M = 0.50
# The SPL penalty area (0.6 m deep, 2.2 m wide): random obstacles keep out of it.
GOAL_AREA_DEPTH_M = 0.6
GOAL_AREA_HALF_WIDTH_M = 1.1

# --- robot ----------------------------------------------------------------------------------
ROBOT_RADIUS_M = 0.15  # footprint disc used for collisions (a Nao is ~0.3 m across)
ROBOT_HEIGHT_M = 0.58
MAX_TURN_RADPS = 0.5  # turning in place, roughly a Nao's omnidirectional walk
# What a bump into an obstacle costs beyond the walk up to it (at most the rest of the command).
BUMP_TIME_S = 1.0
# Rays are cast this high (over the ball, under every obstacle's top).
SONAR_HEIGHT_M = 0.10
RAYS_PER_SLOT = 5
# The world model tracks the ball across the field (A.2.2): in front is enough to see it.
BALL_VIEW_DISTANCE_M = 8.0

# --- ball -----------------------------------------------------------------------------------
BALL_RADIUS_M = 0.0325
BALL_DECELERATION_MPS2 = 0.4
BALL_RESTITUTION = 0.5
BALL_STEP_S = 0.02
KICK_MOTION_TIME_S = 1.5
# The ball is kickable when it lies this far in front of the robot centre (robot frame).
KICK_REACH_X_M = (0.08, 0.35)
KICK_REACH_HALF_Y_M = 0.12

_PATH_SAMPLE_M = 0.01


@dataclass(frozen=True)
class KickSpec:
    """One kick of the portfolio (A.2.4: strong and weak variants).

    Attributes:
        nominal_distance_m: mean rolling distance on an open field.
        distance_spread: base relative spread of the distance, uniform +-; the level's
            motion noise is added to it.
        direction_spread_rad: base direction spread, uniform +-; the level's motion noise
            times pi/2 is added to it (heavy: +12 % -> +10.8 deg).
    """

    nominal_distance_m: float
    distance_spread: float
    direction_spread_rad: float


# 5.7: failures came "from the high variance in both the kick distance and the kick
# direction"; these spreads are that variance (uniform, +-).
KICKS: dict[str, KickSpec] = {
    # The strong shoot: long range, towards the goal centre.
    "shoot": KickSpec(4.0, 0.20, math.radians(5.0)),
    # The weak dribble: nominally 100 cm (chapter 5).
    "dribble": KickSpec(1.0, 0.25, math.radians(10.0)),
}


@dataclass(frozen=True)
class MotionResult:
    """What one motion command did.

    Attributes:
        time_s: simulated time it took.
        distance_m: distance actually travelled (true).
        collided: the robot touched an obstacle, goal part or wall and stopped there.
        completed: the whole commanded motion was executed (not cut by a collision).
    """

    time_s: float
    distance_m: float
    collided: bool
    completed: bool


@dataclass(frozen=True)
class KickResult:
    """What one kick did.

    Attributes:
        kind: "shoot" or "dribble".
        touched: the ball was within reach (otherwise nothing moved).
        distance_m: how far the ball's centre travelled (path length).
        direction_rad: field heading the ball was sent in (after the spread).
        time_s: kick motion plus rolling time.
        outcome: "in_play", "scored", "own_goal" or "out".
    """

    kind: str
    touched: bool
    distance_m: float
    direction_rad: float
    time_s: float
    outcome: str


@dataclass(frozen=True)
class FieldBox:
    """An axis-aligned solid on the field (goal part, wall or obstacle): centre, half sizes."""

    cx: float
    cy: float
    hx: float
    hy: float
    height: float
    kind: str


def _static_boxes(border_walls: bool) -> list[FieldBox]:
    boxes: list[FieldBox] = []
    post_cy = GOAL_WIDTH_M / 2 + GOAL_POST_SIZE_M / 2
    h = GOAL_POST_SIZE_M / 2
    for gx in (OPPONENT_GOAL_X_M, OWN_GOAL_X_M):
        s = 1.0 if gx > 0 else -1.0
        for py in (post_cy, -post_cy):
            boxes.append(FieldBox(gx, py, h, h, GOAL_HEIGHT_M, "goal_post"))
        # The goal frame behind the line: back and two sides.
        back_x = gx + s * (GOAL_DEPTH_M + WALL_THICKNESS_M / 2)
        boxes.append(FieldBox(back_x, 0.0, WALL_THICKNESS_M / 2, post_cy + h, GOAL_HEIGHT_M, "goal_back"))
        side_len = GOAL_DEPTH_M - h
        side_cx = gx + s * (h + side_len / 2)
        for py in (post_cy + h / 2, -(post_cy + h / 2)):
            boxes.append(FieldBox(side_cx, py, side_len / 2, h / 2, GOAL_HEIGHT_M, "goal_side"))
    if border_walls:
        t = WALL_THICKNESS_M / 2
        lx, ly = CARPET_HALF_LENGTH_M + t, CARPET_HALF_WIDTH_M + t
        boxes += [
            FieldBox(lx, 0.0, t, ly + t, WALL_HEIGHT_M, "wall"),
            FieldBox(-lx, 0.0, t, ly + t, WALL_HEIGHT_M, "wall"),
            FieldBox(0.0, ly, lx + t, t, WALL_HEIGHT_M, "wall"),
            FieldBox(0.0, -ly, lx + t, t, WALL_HEIGHT_M, "wall"),
        ]
    return boxes


def _obstacle_box(o: Obstacle) -> FieldBox:
    return FieldBox(o.x_m, o.y_m, o.size_x_m / 2, o.size_y_m / 2, OBSTACLE_HEIGHT_M, o.kind)


def place_random_obstacles(
    n: int,
    rng: np.random.Generator,
    *,
    robot_xy_m: tuple[float, float],
    ball_xy_m: tuple[float, float] | None,
    existing: Sequence[Obstacle] = (),
    robot_clearance_m: float = 0.6,
    ball_clearance_m: float = 0.5,
    min_separation_m: float = 0.5,
) -> tuple[Obstacle, ...]:
    """``n`` standing robots at random inside the field lines, not on the robot, the ball,
    each other or in either goal area. ValueError if they cannot be placed."""
    placed: list[Obstacle] = list(existing)
    new: list[Obstacle] = []
    margin = 0.3
    for _ in range(n):
        for _attempt in range(2000):
            x = float(rng.uniform(-FIELD_LENGTH_M / 2 + margin, FIELD_LENGTH_M / 2 - margin))
            y = float(rng.uniform(-FIELD_WIDTH_M / 2 + margin, FIELD_WIDTH_M / 2 - margin))
            if abs(x) > FIELD_LENGTH_M / 2 - GOAL_AREA_DEPTH_M - 0.2 and abs(y) < GOAL_AREA_HALF_WIDTH_M + 0.2:
                continue
            if math.hypot(x - robot_xy_m[0], y - robot_xy_m[1]) < robot_clearance_m:
                continue
            if ball_xy_m is not None and math.hypot(x - ball_xy_m[0], y - ball_xy_m[1]) < ball_clearance_m:
                continue
            if any(math.hypot(x - o.x_m, y - o.y_m) < min_separation_m for o in placed):
                continue
            o = Obstacle(x, y)
            placed.append(o)
            new.append(o)
            break
        else:
            raise ValueError(f"could not place {n} random obstacles without overlap")
    return tuple(new)


def distort_obstacles(
    obstacles: Sequence[Obstacle], rng: np.random.Generator, *, max_shift_m: float = 0.2
) -> tuple[Obstacle, ...]:
    """Each obstacle moved by U(-max_shift, max_shift) in x and y (7.3: "randomly distorted")."""
    out = []
    for o in obstacles:
        dx, dy = rng.uniform(-max_shift_m, max_shift_m, size=2)
        out.append(Obstacle(o.x_m + float(dx), o.y_m + float(dy), o.size_x_m, o.size_y_m, o.kind))
    return tuple(out)


class FieldWorld:
    """The soccer field, its obstacles, the ball and the holonomic robot (a context manager).

    Args:
        seed: seeds every random draw (obstacles, perception, localisation, motion, kicks;
            one independent stream each), so a run is reproducible.
        uncertainty: a level name of thesis 7.3 ("none", "low", "medium", "moderate",
            "heavy") or an :class:`UncertaintyLevel`.
        obstacles: obstacles placed by configuration.
        random_obstacles: this many more standing robots placed at random (seeded).
        robot_pose: the robot's true starting pose.
        ball_xy_m: the ball's starting position.
        border_walls: walls at the carpet edge (seen by the sonar, stop the robot).
        kicks: the kick portfolio, default :data:`KICKS`.
        ball_occlusion: obstacles hide the ball from the robot (off by default: the world
            model of A.2.2 remembers the ball, and a hidden ball would make the search of
            fig. 5.3 turn forever).
    """

    def __init__(
        self,
        *,
        seed: int,
        uncertainty: str | UncertaintyLevel = "none",
        obstacles: Sequence[Obstacle] | None = None,
        random_obstacles: int = 0,
        robot_pose: Pose2D = Pose2D(-2.5, 0.0, 0.0),
        ball_xy_m: tuple[float, float] = (0.0, 0.0),
        border_walls: bool = True,
        kicks: dict[str, KickSpec] | None = None,
        ball_occlusion: bool = False,
    ) -> None:
        self.ball_occlusion = ball_occlusion
        self.level = uncertainty_level(uncertainty)
        self.seed = seed
        self.kicks = dict(KICKS if kicks is None else kicks)
        streams = np.random.SeedSequence(seed).spawn(5)
        self._rng_obstacles, self._rng_perception, self._rng_pose, self._rng_motion, self._rng_kick = (
            np.random.default_rng(s) for s in streams
        )
        self._cid = p.connect(p.DIRECT)
        if self._cid < 0:
            raise RuntimeError("PyBullet could not open a DIRECT physics client")
        self._static = _static_boxes(border_walls)
        self._pose = robot_pose
        self._belief = robot_pose
        self._ball = (float(ball_xy_m[0]), float(ball_xy_m[1]))
        self._time_s = 0.0
        self._collided = False
        self._ball_state = "in_play"
        self._obstacle_ids: list[int] = []
        self._obstacles: tuple[Obstacle, ...] = ()
        self.last_perception: Perception | None = None
        try:
            self._build_static()
            configured = tuple(obstacles or ())
            extra = place_random_obstacles(
                random_obstacles,
                self._rng_obstacles,
                robot_xy_m=(robot_pose.x_m, robot_pose.y_m),
                ball_xy_m=self._ball,
                existing=configured,
            )
            self.set_obstacles(configured + extra)
        except BaseException:
            p.disconnect(self._cid)
            raise

    # --- lifecycle ------------------------------------------------------------------------
    def __enter__(self) -> FieldWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._cid >= 0:
            try:
                p.disconnect(self._cid)
            finally:
                self._cid = -1

    @property
    def physics_client_id(self) -> int:
        return self._cid

    # --- building -------------------------------------------------------------------------
    def _box_body(self, b: FieldBox, rgba: Sequence[float]) -> int:
        half = [b.hx, b.hy, b.height / 2]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=self._cid)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=list(rgba), physicsClientId=self._cid)
        return p.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis,
            basePosition=[b.cx, b.cy, b.height / 2],
            physicsClientId=self._cid,
        )

    def _build_static(self) -> None:
        cid = self._cid
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
        p.createMultiBody(0.0, plane, physicsClientId=cid)
        for b in self._static:
            self._box_body(b, (1.0, 1.0, 0.0, 1.0) if b.kind.startswith("goal") else (0.9, 0.9, 0.9, 1.0))
        # Robot and ball have visual shapes only: the sonar must not see the robot itself,
        # and the ball is below the rays anyway; their contacts are computed analytically.
        rv = p.createVisualShape(
            p.GEOM_BOX,
            halfExtents=[ROBOT_RADIUS_M, ROBOT_RADIUS_M, ROBOT_HEIGHT_M / 2],
            rgbaColor=[0.2, 0.2, 1.0, 1.0],
            physicsClientId=cid,
        )
        self._robot_id = p.createMultiBody(0.0, -1, rv, physicsClientId=cid)
        bv = p.createVisualShape(
            p.GEOM_SPHERE, radius=BALL_RADIUS_M, rgbaColor=[1.0, 0.5, 0.0, 1.0], physicsClientId=cid
        )
        self._ball_id = p.createMultiBody(0.0, -1, bv, physicsClientId=cid)
        self._sync_bodies()

    def _sync_bodies(self) -> None:
        q = p.getQuaternionFromEuler([0.0, 0.0, self._pose.theta_rad])
        p.resetBasePositionAndOrientation(
            self._robot_id, [self._pose.x_m, self._pose.y_m, ROBOT_HEIGHT_M / 2], q, physicsClientId=self._cid
        )
        p.resetBasePositionAndOrientation(
            self._ball_id, [self._ball[0], self._ball[1], BALL_RADIUS_M], [0, 0, 0, 1], physicsClientId=self._cid
        )

    def set_obstacles(self, obstacles: Sequence[Obstacle]) -> None:
        """Replace the configured obstacles (e.g. between trials)."""
        for bid in self._obstacle_ids:
            p.removeBody(bid, physicsClientId=self._cid)
        self._obstacles = tuple(obstacles)
        self._obstacle_ids = [self._box_body(_obstacle_box(o), (0.8, 0.8, 0.8, 1.0)) for o in self._obstacles]
        boxes = self._static + [_obstacle_box(o) for o in self._obstacles]
        self._boxes = np.array([[b.cx, b.cy, b.hx, b.hy] for b in boxes], dtype=float)

    # --- state ----------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Simulated time since construction."""
        return self._time_s

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        return self._obstacles

    @property
    def static_boxes(self) -> tuple[FieldBox, ...]:
        """Goal posts, goal frames and carpet walls (kinds goal_post, goal_back, goal_side, wall)."""
        return tuple(self._static)

    @property
    def believed_pose(self) -> Pose2D:
        """The robot's current belief: the last perception's pose moved by odometry since."""
        return self._belief

    def truth(self) -> FieldTruth:
        """Ground truth (for metrics and scripted teachers only)."""
        return FieldTruth(
            robot_pose=self._pose,
            ball_xy_m=self._ball,
            obstacles=self._obstacles,
            ball_in_opponent_goal=self._ball_state == "scored",
            ball_in_own_goal=self._ball_state == "own_goal",
            ball_out=self._ball_state == "out",
            collided=self._collided,
        )

    def place_robot(self, pose: Pose2D) -> None:
        """Put the robot at ``pose`` (truth and belief), e.g. at the start of a trial."""
        self._pose = pose
        self._belief = pose
        self._sync_bodies()

    def place_ball(self, xy_m: tuple[float, float]) -> None:
        """Put the ball at ``xy_m`` and back in play."""
        self._ball = (float(xy_m[0]), float(xy_m[1]))
        self._ball_state = "in_play"
        self._sync_bodies()

    def reset(
        self,
        *,
        robot_pose: Pose2D,
        ball_xy_m: tuple[float, float] | None = None,
        obstacles: Sequence[Obstacle] | None = None,
    ) -> None:
        """Start a new trial in the same world: place robot (and ball, obstacles if given),
        forget events and the last perception, and set the clock back to zero. The random
        streams go on (trials differ; the whole sequence is still fixed by the seed)."""
        if obstacles is not None:
            self.set_obstacles(obstacles)
        self.place_robot(robot_pose)
        if ball_xy_m is not None:
            self.place_ball(ball_xy_m)
        self.clear_events()
        self.last_perception = None
        self._time_s = 0.0

    def clear_events(self) -> None:
        """Forget ``collided`` and the ball's goal/out state (the ball stays where it is)."""
        self._collided = False
        self._ball_state = "in_play"

    def wait(self, dt_s: float) -> None:
        """Let simulated time pass with nothing moving."""
        self._time_s += max(0.0, float(dt_s))

    # --- perception -----------------------------------------------------------------------
    def sonar(self, pose: Pose2D | None = None) -> np.ndarray:
        """(15,) noiseless free distance per slot from ``pose`` (default the true pose): the
        minimum over ``RAYS_PER_SLOT`` rays spread inside each slot, or MAX_FREE_DISTANCE_M."""
        pose = self._pose if pose is None else pose
        offsets = np.linspace(-0.4, 0.4, RAYS_PER_SLOT) * SLOT_WIDTH_RAD
        bearings = (pose.theta_rad + SLOT_CENTRES_RAD[:, None] + offsets[None, :]).ravel()
        start = [pose.x_m, pose.y_m, SONAR_HEIGHT_M]
        ends = np.stack(
            [
                pose.x_m + MAX_FREE_DISTANCE_M * np.cos(bearings),
                pose.y_m + MAX_FREE_DISTANCE_M * np.sin(bearings),
                np.full(bearings.shape, SONAR_HEIGHT_M),
            ],
            axis=1,
        )
        hits = p.rayTestBatch([start] * len(bearings), ends.tolist(), physicsClientId=self._cid)
        frac = np.array([h[2] if h[0] >= 0 else 1.0 for h in hits])
        return (frac * MAX_FREE_DISTANCE_M).reshape(N_SLOTS, RAYS_PER_SLOT).min(axis=1)

    def see_ball(self) -> tuple[float, float] | None:
        """(distance_m, bearing_rad) of the ball relative to the robot, if in view: in front
        (the head scan covers 180 degrees), nearer than BALL_VIEW_DISTANCE_M, not hidden
        behind an obstacle (if ``ball_occlusion``), and not in a goal. With free-space noise
        f the distance is scaled by 1 + U(-f/2, f/2) and the bearing moved by U(-f, f) * 6 deg."""
        dx, dy = self._ball[0] - self._pose.x_m, self._ball[1] - self._pose.y_m
        d = math.hypot(dx, dy)
        b = wrap_angle(math.atan2(dy, dx) - self._pose.theta_rad)
        if d > BALL_VIEW_DISTANCE_M or abs(b) > math.pi / 2 or self._ball_state in ("scored", "own_goal"):
            return None
        if self.ball_occlusion and d > ROBOT_RADIUS_M:
            hit = p.rayTest(
                [self._pose.x_m, self._pose.y_m, SONAR_HEIGHT_M],
                [self._ball[0], self._ball[1], SONAR_HEIGHT_M],
                physicsClientId=self._cid,
            )[0]
            if hit[0] >= 0 and hit[2] < 1.0:
                return None
        f = self.level.free_space_noise
        if f > 0.0:
            e_d, e_b = self._rng_perception.uniform(-f, f, size=2)
            d *= 1.0 + 0.5 * e_d
            b = wrap_angle(b + e_b * SLOT_WIDTH_RAD / 2)
        return (d, b)

    def perceive(self) -> Perception:
        """The robot's perception at a decision point (takes no simulated time; the head scan
        is charged by the skills): noisy free space, goal flags and goal distance from the
        believed pose, the believed pose itself, the ball if in view."""
        distances = noisy_free_space(self.sonar(), self.level, self._rng_perception)
        believed = noisy_pose(self._pose, self.level, self._rng_pose)
        self._belief = believed
        fs = FreeSpace(distances_m=distances, goal_flags=goal_flags(believed), goal_distance_m=goal_distance_m(believed))
        self.last_perception = Perception(free_space=fs, believed_pose=believed, ball_relative=self.see_ball())
        return self.last_perception

    # --- motion ---------------------------------------------------------------------------
    def clearance_m(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Per point, the distance to the nearest obstacle, goal part or wall (0 inside one);
        vectorised, for planners with privileged knowledge (scripted teachers)."""
        xs, ys = np.atleast_1d(np.asarray(xs, dtype=float)), np.atleast_1d(np.asarray(ys, dtype=float))
        b = self._boxes
        qx = np.maximum(np.abs(xs[:, None] - b[None, :, 0]) - b[None, :, 2], 0.0)
        qy = np.maximum(np.abs(ys[:, None] - b[None, :, 1]) - b[None, :, 3], 0.0)
        return np.hypot(qx, qy).min(axis=1)

    def in_collision(self, x_m: float, y_m: float, radius_m: float = ROBOT_RADIUS_M) -> bool:
        """Whether a disc of ``radius_m`` at (x, y) touches an obstacle, goal part or wall."""
        return bool(self.clearance_m(np.array([x_m]), np.array([y_m]))[0] < radius_m)

    def move_relative(self, dx_m: float, dy_m: float, dtheta_rad: float, *, speed_mps: float = MAX_SPEED_MPS) -> MotionResult:
        """Command a displacement in the robot frame (holonomic: translate and turn at once).

        The duration is ``max(length / speed, |dtheta| / MAX_TURN_RADPS)`` over the commanded
        and the executed motion, with speed clamped to MAX_SPEED_MPS; the executed
        displacement carries the level's motion noise; the belief moves by the commanded
        displacement (odometry). On contact the robot stops there and the time is the walk up
        to it plus BUMP_TIME_S (at most the rest of the commanded duration).
        """
        speed = min(max(float(speed_mps), 1e-6), MAX_SPEED_MPS)
        ex, ey, eth = noisy_displacement(dx_m, dy_m, dtheta_rad, self.level, self._rng_motion)
        # Timed by the larger of the commanded and the executed motion, so the true speed
        # never exceeds the limit, whatever the motion noise.
        duration = max(
            math.hypot(dx_m, dy_m) / speed, math.hypot(ex, ey) / speed, max(abs(dtheta_rad), abs(eth)) / MAX_TURN_RADPS
        )
        p0 = self._pose
        c, s = math.cos(p0.theta_rad), math.sin(p0.theta_rad)
        fx, fy = c * ex - s * ey, s * ex + c * ey
        n = max(1, int(math.ceil(math.hypot(fx, fy) / _PATH_SAMPLE_M)))
        t = np.linspace(0.0, 1.0, n + 1)
        clear = self.clearance_m(p0.x_m + t * fx, p0.y_m + t * fy) >= ROBOT_RADIUS_M
        # A robot already touching something may still move away from it.
        clear[0] = True
        blocked = np.flatnonzero(~clear)
        k = 1.0 if blocked.size == 0 else float(t[blocked[0] - 1])
        collided = blocked.size > 0
        self._pose = Pose2D(float(p0.x_m + k * fx), float(p0.y_m + k * fy), float(wrap_angle(p0.theta_rad + k * eth)))
        b = self._belief
        cb, sb = math.cos(b.theta_rad), math.sin(b.theta_rad)
        self._belief = Pose2D(
            b.x_m + k * (cb * dx_m - sb * dy_m), b.y_m + k * (sb * dx_m + cb * dy_m), wrap_angle(b.theta_rad + k * dtheta_rad)
        )
        self._collided = self._collided or collided
        # A bump is not free: the walk stops and recovers (so a robot pushing against an
        # obstacle still spends time and a time-limited loop ends).
        spent = k * duration + (min(BUMP_TIME_S, (1.0 - k) * duration) if collided else 0.0)
        self._time_s += spent
        self._sync_bodies()
        return MotionResult(time_s=spent, distance_m=k * math.hypot(fx, fy), collided=collided, completed=not collided)

    def drive(self, vx_mps: float, vy_mps: float, omega_radps: float, dt_s: float) -> MotionResult:
        """Hold a robot-frame velocity for ``dt_s`` (clamped to MAX_SPEED_MPS and MAX_TURN_RADPS)."""
        speed = math.hypot(vx_mps, vy_mps)
        k = MAX_SPEED_MPS / speed if speed > MAX_SPEED_MPS else 1.0
        omega = max(-MAX_TURN_RADPS, min(MAX_TURN_RADPS, omega_radps))
        return self.move_relative(vx_mps * k * dt_s, vy_mps * k * dt_s, omega * dt_s)

    def turn(self, dtheta_rad: float) -> MotionResult:
        """Turn in place by ``dtheta_rad`` (robot frame)."""
        return self.move_relative(0.0, 0.0, dtheta_rad)

    def walk_to(
        self,
        x_m: float,
        y_m: float,
        *,
        heading_rad: float | None = None,
        max_time_s: float | None = None,
        speed_mps: float = MAX_SPEED_MPS,
    ) -> MotionResult:
        """Walk towards the field point (x, y) as planned from the current belief.

        Args:
            x_m, y_m: destination in field coordinates.
            heading_rad: field heading to end with; default: face the destination.
            max_time_s: stop after this much simulated time (the walk is cut
                proportionally, turn included), e.g. one decision segment.
            speed_mps: walking speed, clamped to MAX_SPEED_MPS.
        """
        b = self._belief
        gx, gy = x_m - b.x_m, y_m - b.y_m
        c, s = math.cos(b.theta_rad), math.sin(b.theta_rad)
        dx, dy = c * gx + s * gy, -s * gx + c * gy
        if heading_rad is None:
            heading_rad = math.atan2(gy, gx) if math.hypot(gx, gy) > 1e-9 else b.theta_rad
        dth = wrap_angle(heading_rad - b.theta_rad)
        if max_time_s is not None:
            speed = min(max(float(speed_mps), 1e-6), MAX_SPEED_MPS)
            needed = max(math.hypot(dx, dy) / speed, abs(dth) / MAX_TURN_RADPS)
            if needed > max_time_s > 0.0:
                k = max_time_s / needed
                dx, dy, dth = dx * k, dy * k, dth * k
            elif max_time_s <= 0.0:
                dx = dy = dth = 0.0
        return self.move_relative(dx, dy, dth, speed_mps=speed_mps)

    # --- the ball -------------------------------------------------------------------------
    def ball_in_reach(self) -> bool:
        """The ball lies in front of the robot's feet, where a kick touches it."""
        dx, dy = self._ball[0] - self._pose.x_m, self._ball[1] - self._pose.y_m
        c, s = math.cos(self._pose.theta_rad), math.sin(self._pose.theta_rad)
        fx, fy = c * dx + s * dy, -s * dx + c * dy
        return KICK_REACH_X_M[0] <= fx <= KICK_REACH_X_M[1] and abs(fy) <= KICK_REACH_HALF_Y_M

    def kick(self, kind: str, *, bearing_rad: float = 0.0) -> KickResult:
        """Kick the ball with the portfolio's ``kind`` towards ``bearing_rad`` (robot frame).

        Distance and direction get the kick's spread (base plus the level's motion noise);
        the ball then rolls until it stops, scores or leaves the field. The simulated time
        is the kick motion plus the rolling time (the robot watches the ball).
        """
        try:
            spec = self.kicks[kind]
        except KeyError:
            raise ValueError(f"unknown kick {kind!r}; allowed: {', '.join(self.kicks)}") from None
        if not self.ball_in_reach():
            self._time_s += KICK_MOTION_TIME_S
            return KickResult(kind, False, 0.0, self._pose.theta_rad + bearing_rad, KICK_MOTION_TIME_S, self._ball_state)
        m = self.level.motion_noise
        e_d, e_a = self._rng_kick.uniform(-1.0, 1.0, size=2)
        distance = spec.nominal_distance_m * max(0.0, 1.0 + e_d * (spec.distance_spread + m))
        direction = wrap_angle(
            self._pose.theta_rad + bearing_rad + e_a * (spec.direction_spread_rad + m * math.pi / 2)
        )
        self._ball_state = "in_play"
        travelled, roll_s = self._roll(distance, direction)
        t = KICK_MOTION_TIME_S + roll_s
        self._time_s += t
        self._sync_bodies()
        return KickResult(kind, True, float(travelled), float(direction), float(t), self._ball_state)

    def _roll(self, distance_m: float, direction_rad: float) -> tuple[float, float]:
        a = BALL_DECELERATION_MPS2
        v = math.sqrt(2.0 * a * distance_m)
        vx, vy = v * math.cos(direction_rad), v * math.sin(direction_rad)
        x, y = self._ball
        b = self._boxes
        r = BALL_RADIUS_M
        travelled = t = 0.0
        half_l, half_w, half_g = FIELD_LENGTH_M / 2, FIELD_WIDTH_M / 2, GOAL_WIDTH_M / 2
        while v > 1e-6:
            dt = min(BALL_STEP_S, v / a)
            # Constant deceleration: the step's mean speed is v - a*dt/2.
            step = (v - 0.5 * a * dt) * dt
            ux, uy = vx / v, vy / v
            nx, ny = x + ux * step, y + uy * step
            # Bounce off the first box the ball centre entered (boxes grown by the radius).
            px = b[:, 2] + r - np.abs(nx - b[:, 0])
            py = b[:, 3] + r - np.abs(ny - b[:, 1])
            inside = np.flatnonzero((px > 0) & (py > 0))
            v -= a * dt
            t += dt
            if inside.size:
                i = int(inside[0])
                if px[i] < py[i]:
                    nx = b[i, 0] + math.copysign(b[i, 2] + r, x - b[i, 0])
                    ux = -ux
                else:
                    ny = b[i, 1] + math.copysign(b[i, 3] + r, y - b[i, 1])
                    uy = -uy
                v *= BALL_RESTITUTION
            travelled += math.hypot(nx - x, ny - y)
            # Goal line crossings (x = +-3): inside the mouth is a goal, outside is out.
            for gx, state in ((half_l, "scored"), (-half_l, "own_goal")):
                if (x < gx <= nx) if gx > 0 else (nx <= gx < x):
                    yc = y + (ny - y) * (gx - x) / (nx - x)
                    if abs(yc) < half_g:
                        self._ball_state = state
                        self._ball = (gx + math.copysign(0.1, gx), yc)
                    else:
                        self._ball_state = "out"
                        self._ball = (gx, yc)
                    return travelled, t
            if abs(ny) > half_w:
                self._ball_state = "out"
                self._ball = (nx, math.copysign(half_w, ny))
                return travelled, t
            x, y = nx, ny
            vx, vy = v * ux, v * uy
            self._ball = (x, y)
        return travelled, t

