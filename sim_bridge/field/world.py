"""The simulated SPL soccer field of thesis appendix A and 7.1, in PyBullet DIRECT.

:class:`FieldWorld` holds the state (true pose, belief, ball, obstacles, simulated time, the
seeded random streams) and composes the modules of one idea each:

- :mod:`~sim_bridge.field.geometry`: goals, walls and obstacles as boxes, clearances;
- :mod:`~sim_bridge.field.perception`: the visual sonar and the ball's sighting;
- :mod:`~sim_bridge.field.motion`: the holonomic robot, its contacts and odometry;
- :mod:`~sim_bridge.field.ball`: the kicks and the rolling ball.

Obstacles, goal parts and walls are PyBullet bodies (what the sonar's rays hit); the robot
and the ball are visual only, their contacts computed analytically. The believed pose is
replaced at every :meth:`FieldWorld.perceive` (truth plus self-position noise) and moved by
odometry in between. Time is simulated: every motion, scan or kick adds its duration to
``time_s``. It offers what the task domains' world protocols ask for
(``robot_side.tasks.obstacle.behaviour.ObstacleWorld``, ``robot_side.tasks.dribble.skills.BallWorld``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pybullet as p

from robot_side.link.field_geometry import FieldTruth, Obstacle, Pose2D, goal_distance_m, goal_flags
from robot_side.link.task_wire import MAX_SPEED_MPS, FreeSpace, Perception
from sim_bridge.field import ball as _ball
from sim_bridge.field import motion as _motion
from sim_bridge.field import perception as _perception
from sim_bridge.field.ball import (
    BALL_RADIUS_M,
    KICK_MOTION_TIME_S,
    KICKS,
    KickResult,
    KickSpec,
)
from sim_bridge.field.geometry import (  # noqa: F401 - the field's dimensions, also read from here
    CARPET_HALF_LENGTH_M,
    CARPET_HALF_WIDTH_M,
    GOAL_AREA_DEPTH_M,
    GOAL_AREA_HALF_WIDTH_M,
    GOAL_DEPTH_M,
    ROBOT_HEIGHT_M,
    ROBOT_RADIUS_M,
    FieldBox,
    box_array,
    clearance_m,
    distort_obstacles,
    obstacle_box,
    place_random_obstacles,
    static_boxes,
)
from sim_bridge.field.motion import MotionResult
from sim_bridge.field.uncertainty_levels import (
    UncertaintyLevel,
    noisy_free_space,
    noisy_pose,
    uncertainty_level,
)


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
        self._static = static_boxes(border_walls)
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
        self._obstacle_ids = [self._box_body(obstacle_box(o), (0.8, 0.8, 0.8, 1.0)) for o in self._obstacles]
        self._boxes = box_array(self._static + [obstacle_box(o) for o in self._obstacles])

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

    # --- perception (sim_bridge.field.perception) -------------------------------------------
    def sonar(self, pose: Pose2D | None = None) -> np.ndarray:
        """(15,) noiseless free distance per slot from ``pose`` (default the true pose)."""
        return _perception.sonar(self._cid, self._pose if pose is None else pose)

    def see_ball(self) -> tuple[float, float] | None:
        """(distance_m, bearing_rad) of the ball relative to the robot, if in view
        (:func:`sim_bridge.field.perception.see_ball`)."""
        return _perception.see_ball(self._cid, self._pose, self._ball,
                                    in_goal=self._ball_state in ("scored", "own_goal"),
                                    occlusion=self.ball_occlusion, level=self.level, rng=self._rng_perception)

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

    # --- motion (sim_bridge.field.motion) ------------------------------------------------------
    def clearance_m(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Per point, the distance to the nearest obstacle, goal part or wall (0 inside one);
        vectorised, for planners with privileged knowledge (scripted teachers)."""
        return clearance_m(self._boxes, xs, ys)

    def in_collision(self, x_m: float, y_m: float, radius_m: float = ROBOT_RADIUS_M) -> bool:
        """Whether a disc of ``radius_m`` at (x, y) touches an obstacle, goal part or wall."""
        return bool(self.clearance_m(np.array([x_m]), np.array([y_m]))[0] < radius_m)

    def move_relative(self, dx_m: float, dy_m: float, dtheta_rad: float, *, speed_mps: float = MAX_SPEED_MPS) -> MotionResult:
        """Command a displacement in the robot frame (:func:`sim_bridge.field.motion.move`)."""
        self._pose, self._belief, result = _motion.move(
            self._pose, self._belief, self._boxes, dx_m, dy_m, dtheta_rad, level=self.level, rng=self._rng_motion,
            speed_mps=speed_mps)
        self._collided = self._collided or result.collided
        self._time_s += result.time_s
        self._sync_bodies()
        return result

    def drive(self, vx_mps: float, vy_mps: float, omega_radps: float, dt_s: float) -> MotionResult:
        """Hold a robot-frame velocity for ``dt_s`` (clamped to MAX_SPEED_MPS and MAX_TURN_RADPS)."""
        return self.move_relative(*_motion.velocity_command(vx_mps, vy_mps, omega_radps, dt_s))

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
        dx, dy, dth = _motion.walk_to_command(self._belief, x_m, y_m, heading_rad=heading_rad,
                                              max_time_s=max_time_s, speed_mps=speed_mps)
        return self.move_relative(dx, dy, dth, speed_mps=speed_mps)

    # --- the ball (sim_bridge.field.ball) ------------------------------------------------------
    def ball_in_reach(self) -> bool:
        """The ball lies in front of the robot's feet, where a kick touches it."""
        return _ball.in_reach(self._pose, self._ball)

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
        distance, direction = _ball.kick_draw(spec, self._pose.theta_rad + bearing_rad, level=self.level,
                                              rng=self._rng_kick)
        self._ball, self._ball_state, travelled, roll_s = _ball.roll(self._ball, self._boxes, distance, direction)
        t = KICK_MOTION_TIME_S + roll_s
        self._time_s += t
        self._sync_bodies()
        return KickResult(kind, True, float(travelled), float(direction), float(t), self._ball_state)
