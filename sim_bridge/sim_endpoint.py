"""``SimNaoEndpoint``: the mesh-free Nao H25 V5 in PyBullet behind the ``RobotEndpoint`` protocol.

Control and physics:

* The control tick is 50 Hz (``period_s = 0.02``, as ALMotion on a V5). Each tick runs
  ``physics_hz / 50`` physics substeps. The default is 250 Hz (5 substeps, 20 solver
  iterations), the issue's floor and close to PyBullet's own 240 Hz default. Why not more:
  one substep of this 24-motor multibody on the carpet heightfield costs about 0.24 ms
  whatever the rate, so 500 Hz gave a real-time factor of only 5-7 on this shared 2-core
  machine (10 iterations or merging the fixed frame links saved under 10 %), against about
  12 at 250 Hz (``mrmc bench sim``), and the episode runs and walk-cycle capture need many
  simulated minutes. What 250 Hz costs: foot impacts are resolved more softly (at 1000 Hz
  a landing foot's FSR peak is about twice the body weight, at 250 Hz barely above it).
  Pass ``physics_hz=500`` (or 1000) where contact detail matters more than speed.
* Joints are PyBullet position motors whose force is capped at the joint's ``max_effort_nm``
  (times the episode's motor-strength factor) and whose speed is capped at its
  ``max_velocity_radps``. The position gain gives a first-order response with a time
  constant of ``JOINT_TIME_CONSTANT_S`` (about two ticks, like a Nao following ALMotion),
  so joints lag their command rather than snapping to it as PyBullet's unlimited default
  would. Under load a Nao servo (a P controller) also sags: each tick the target is offset
  by the joint's motor torque over its stiffness, which is set so that holding the full
  rated effort costs ``compliance_rad_at_max_effort`` (0.08 rad); weaker motors of an
  episode sag more. This is the actuation error of thesis figure 4.2 (the stance ankle
  diverging from its command under the body's weight).
* LHipYawPitch and RHipYawPitch are one motor: the right joint has no motor of its own and
  follows the left through a gear constraint; every command is also passed through
  ``clamp_to_limits``, which makes the right one equal to the left.
* The hands are not joints in the model; ``LHand``/``RHand`` report their last command.

Sensors (``read_sensors``), in NAOqi units and signs, computed once at the end of each tick
(so reading twice in a tick returns the same values, as ALMemory does between DCM cycles) by
``sim_bridge.sim_sensors`` from the true state: accelerometer (m/s^2 or V2 counts), gyroscope,
AngleX/AngleY, joint encoders, FSRs. The servo model (gear play, calibration, sag, heating,
effort caps) is ``sim_bridge.actuation``; this module builds the episode (world, robot, draws)
and runs the physics.

``t_mono_ns`` is ``time.monotonic_ns()`` when the frame was read; simulated time is
``sim_time_s``. Ground truth is a separate method for metrics and scripted teachers.
"""

from __future__ import annotations

import math
import re
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p

from robot_side.endpoints.protocol import (
    STANDARD_GRAVITY_MPS2,
    EndpointError,
    GroundTruth,
    SensorFrame,
)
from robot_side.nao_model.body import (
    BODY_JOINT_NAMES,
    BODY_JOINTS,
    JOINT_INDEX,
    clamp_to_limits,
)
from robot_side.nao_model import params
from robot_side.nao_model.urdf import write_urdf
from robot_side.recording.viewer import has_display
from sim_bridge.actuation import ServoActuation
from sim_bridge.sim_sensors import ACCELEROMETER_SCALES, SensorSynthesis, fsr_kg, rotation
from sim_bridge.walk_uncertainty import (
    UncertaintyConfig,
    draw_episode,
    draw_robot,
    draw_servo_episode,
    resolve_uncertainty,
)
from sim_bridge.walk_floor import Floor, build_floor

CONTROL_PERIOD_S = 0.02
DEFAULT_PHYSICS_HZ = 250
DEFAULT_SOLVER_ITERATIONS = 20
# First-order time constant of a joint following its position command (unloaded).
JOINT_TIME_CONSTANT_S = 0.03
# Servo compliance: the sag of a joint holding its full rated effort (P-controller error).
DEFAULT_COMPLIANCE_RAD = 0.08
# The robot's mass, for the carpet's critical damping (kg; the model's is 5.3).
CARPET_DAMPING_MASS_KG = 5.0
# The HipYawPitch linkage is rigid next to the motors: its constraint may push far harder (N m).
HIP_YAW_PITCH_LINK_MAX_FORCE = 100.0
SETTLE_S = 0.5
# Fallen: torso frame lower than this, or tilted more than this.
FALLEN_TORSO_HEIGHT_M = 0.2
FALLEN_TILT_RAD = math.radians(50.0)


def stand_init_posture() -> np.ndarray:
    """A Nao "StandInit"-like crouch in body order: knees bent, torso upright, arms down."""
    q = {
        "LShoulderPitch": 1.4, "LShoulderRoll": 0.15, "LElbowYaw": -1.2, "LElbowRoll": -0.5,
        "RShoulderPitch": 1.4, "RShoulderRoll": -0.15, "RElbowYaw": 1.2, "RElbowRoll": 0.5,
        "LHand": 0.25, "RHand": 0.25,
        "LHipPitch": -0.45, "LKneePitch": 0.9, "LAnklePitch": -0.45,
        "RHipPitch": -0.45, "RKneePitch": 0.9, "RAnklePitch": -0.45,
    }
    out = np.zeros(len(BODY_JOINT_NAMES))
    for name, value in q.items():
        out[JOINT_INDEX[name]] = value
    return out


def shift_torso_com(urdf_path: Path, shift_xy_m: tuple[float, float]) -> None:
    """Move the torso's centre of mass by (dx, dy) in the written model (a mass-distribution error)."""
    text = urdf_path.read_text()
    head = f'<link name="{params.ROOT_LINK}">'
    start = text.index(head)
    match = re.compile(r'<origin xyz="([^"]+)"').search(text, start)
    x, y, z = (float(v) for v in match.group(1).split())
    moved = f'<origin xyz="{x + shift_xy_m[0]:.9g} {y + shift_xy_m[1]:.9g} {z:.9g}"'
    urdf_path.write_text(text[:match.start()] + moved + text[match.end():])


class SimNaoEndpoint:
    """A simulated Nao H25 V5 (PyBullet: DIRECT, or its GUI window with ``gui=True``, which needs a
    display); RobotEndpoint + SteppedEndpoint + GroundTruthSource."""

    joint_names: tuple[str, ...] = BODY_JOINT_NAMES
    period_s: float = CONTROL_PERIOD_S

    def __init__(
        self,
        *,
        seed: int = 0,
        uncertainty: str | UncertaintyConfig | dict[str, Any] = "none",
        physics_hz: int = DEFAULT_PHYSICS_HZ,
        solver_iterations: int = DEFAULT_SOLVER_ITERATIONS,
        accelerometer_scale: str = "mps2",
        compliance_rad_at_max_effort: float = DEFAULT_COMPLIANCE_RAD,
        initial_joint_positions_rad: np.ndarray | list[float] | None = None,
        gui: bool = False,
        stripes: bool | None = None,
        url: str | None = None,
        period_s: float = CONTROL_PERIOD_S,
    ) -> None:
        self.seed = int(seed)
        self.uncertainty = resolve_uncertainty(uncertainty)
        physics_hz = int(physics_hz)
        # The control period: 0.02 s (ALMotion's); a LoLA server steps it every 0.012 s.
        self.period_s = float(period_s)
        substeps = physics_hz * self.period_s
        if physics_hz < 250 or abs(substeps - round(substeps)) > 1e-6 or round(substeps) < 1:
            raise ValueError(f"physics_hz = {physics_hz}: must be >= 250 and a whole number of steps per "
                             f"{self.period_s:g} s control period (a multiple of 50 at 0.02 s)")
        self.physics_hz = physics_hz
        self.substeps_per_tick = int(round(substeps))
        if not 1 <= int(solver_iterations) <= 500:
            raise ValueError(f"solver_iterations = {solver_iterations}: must be in 1..500")
        self.solver_iterations = int(solver_iterations)
        if accelerometer_scale not in ACCELEROMETER_SCALES:
            raise ValueError(f"accelerometer_scale = {accelerometer_scale!r}: must be one of {ACCELEROMETER_SCALES}")
        self.accelerometer_scale = accelerometer_scale
        if not 0.0 <= float(compliance_rad_at_max_effort) <= 0.5:
            raise ValueError(f"compliance_rad_at_max_effort = {compliance_rad_at_max_effort}: must be in 0..0.5")
        self.compliance_rad_at_max_effort = float(compliance_rad_at_max_effort)
        if initial_joint_positions_rad is None:
            initial = stand_init_posture()
        else:
            initial = np.asarray(initial_joint_positions_rad, dtype=float)
            if initial.shape != (len(BODY_JOINT_NAMES),) or not np.all(np.isfinite(initial)):
                raise ValueError(f"initial_joint_positions_rad must be ({len(BODY_JOINT_NAMES)},) finite values")
        self.initial_joint_positions_rad = clamp_to_limits(initial)
        self.gui = bool(gui)
        # The floor's metre stripes are only seen: built where something renders (the GUI, a
        # snapshot: stripes=True); left out they leave the physics as it is and each physics
        # step a little cheaper (21 bodies fewer for Bullet to step).
        self.stripes = self.gui if stripes is None else bool(stripes)
        if url is not None and not str(url).startswith("sim"):
            raise ValueError(f"url {url!r} is not a sim URL")
        # Set on __enter__:
        self.client_id: int = -1
        self.robot_id: int = -1
        self.floor: Floor | None = None
        self.link_index: dict[str, int] = {}
        self.joint_index: dict[str, int] = {}
        self.sim_time_s = 0.0
        self.tick = 0
        self.sensors: SensorSynthesis | None = None
        # Wall-clock duration of every physics substep, when a benchmark asks for it.
        self.record_step_times = False
        self.step_times_ns: list[int] = []
        # Wall-clock nanoseconds spent per part of the tick since the episode began (``mrmc bench sim``):
        # actuation (command, servo model, motors), physics (the substeps), sensors (state read
        # back, the frame synthesised and handed out).
        self.tick_cost_ns = {"actuation": 0, "physics": 0, "sensors": 0}
        # Wall-clock nanoseconds the episode took to build (``mrmc bench sim``): the floor (the
        # carpet's heightfield), the robot (its model loaded, indexed, its servos drawn and
        # spawned) and the settle in the initial posture (its physics and servo model).
        self.build_cost_ns = {"floor": 0, "robot": 0, "settle": 0}
        # Each tick's motor targets and effort caps, when a benchmark asks for them (replay_motors).
        self.motor_log: list[tuple[list[float], list[float]]] | None = None
        self._urdf_dir: Path | None = None

    # ----------------------------------------------------------------- session
    def __enter__(self) -> SimNaoEndpoint:
        if self.client_id >= 0:
            raise EndpointError("SimNaoEndpoint is already entered")
        if self.gui and not has_display():
            raise EndpointError("[endpoint.options] gui = true: PyBullet's GUI needs a display and there is none "
                                "here (DISPLAY and WAYLAND_DISPLAY unset); leave gui out to run headless")
        self.client_id = p.connect(p.GUI if self.gui else p.DIRECT)
        if self.client_id < 0:
            raise EndpointError("PyBullet refused a new physics client")
        try:
            self._urdf_dir = Path(tempfile.mkdtemp(prefix="mrmc-nao-"))
            self._urdf_path = write_urdf(self._urdf_dir)
            self.robot = draw_robot(self.uncertainty, BODY_JOINT_NAMES)
            if self.robot.torso_com_shift_m != (0.0, 0.0):
                shift_torso_com(self._urdf_path, self.robot.torso_com_shift_m)
            self._build_episode(self.seed)
        except BaseException:
            self._disconnect()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self._disconnect()

    def _disconnect(self) -> None:
        try:
            if self.client_id >= 0 and p.isConnected(self.client_id):
                p.disconnect(self.client_id)
        finally:
            self.client_id = -1
            self.robot_id = -1
            if self._urdf_dir is not None:
                shutil.rmtree(self._urdf_dir, ignore_errors=True)
                self._urdf_dir = None

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode in the same physics client (``seed`` None: the same seed again)."""
        self._require()
        if seed is not None:
            self.seed = int(seed)
        self._build_episode(self.seed)

    def _require(self) -> None:
        if self.client_id < 0 or not p.isConnected(self.client_id):
            raise EndpointError("SimNaoEndpoint is not entered (or its physics client is gone)")

    # ----------------------------------------------------------------- building
    def _build_episode(self, seed: int) -> None:
        cid = self.client_id
        p.resetSimulation(physicsClientId=cid)
        dt = 1.0 / self.physics_hz
        p.setPhysicsEngineParameter(
            fixedTimeStep=dt, numSubSteps=0, numSolverIterations=self.solver_iterations,
            deterministicOverlappingPairs=1, physicsClientId=cid,
        )
        p.setGravity(0.0, 0.0, -STANDARD_GRAVITY_MPS2, physicsClientId=cid)
        u = self.uncertainty
        # Independent streams, so that e.g. turning pushes off leaves the sensor noise alone.
        episode_rng = np.random.default_rng([seed, 1])
        self._sensor_rng = np.random.default_rng([seed, 2])
        self._push_rng = np.random.default_rng([seed, 3])
        n_model = len(BODY_JOINT_NAMES)
        self.episode = draw_episode(u, episode_rng, n_model)
        self.servo_episode = draw_servo_episode(u, np.random.default_rng([seed, 4]))
        t_floor = time.perf_counter_ns()
        self.floor = build_floor(
            cid, friction=self.episode.floor_friction, carpet_amplitude_m=u.carpet_amplitude_m,
            carpet_wavelength_m=u.carpet_wavelength_m, carpet_seed=self.episode.carpet_seed,
            slope_rp_rad=self.episode.floor_slope_rp_rad, stripes=self.stripes,
        )
        k = self.servo_episode.carpet_stiffness_npm
        if k > 0.0:
            # The carpet gives: a spring-damper contact instead of Bullet's rigid one.
            damping = u.carpet_damping_ratio * 2.0 * math.sqrt(k * CARPET_DAMPING_MASS_KG)
            p.changeDynamics(self.floor.body_id, -1, contactStiffness=k, contactDamping=damping, physicsClientId=cid)
        t_robot = time.perf_counter_ns()
        self.robot_id = p.loadURDF(
            str(self._urdf_path), basePosition=(0.0, 0.0, 1.0),
            flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid,
        )
        self._index_model()
        self._masses = np.array(
            [p.getDynamicsInfo(self.robot_id, i, physicsClientId=cid)[0] for i in range(-1, self._n_links)]
        )
        dyn = p.getDynamicsInfo(self.robot_id, -1, physicsClientId=cid)
        self._base_inertial_pose = (tuple(dyn[3]), tuple(dyn[4]))
        self._torso_from_inertial = p.invertTransform(*self._base_inertial_pose)
        # No artificial damping: the servo model (lag, effort cap, sag) is the joints' dynamics.
        for j in self._pb_joints:
            p.changeDynamics(self.robot_id, j, linearDamping=0.0, angularDamping=0.0,
                             jointDamping=0.0, physicsClientId=cid)
        p.changeDynamics(self.robot_id, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        for foot in params.FOOT_LINKS:
            p.changeDynamics(self.robot_id, self.link_index[foot], lateralFriction=1.0, physicsClientId=cid)
        spec = {j.name: j for j in BODY_JOINTS}
        rated = np.array([spec[BODY_JOINT_NAMES[b]].max_effort_nm for b in self._body_of_pb])
        self.servos = ServoActuation(
            u, rated_effort_nm=rated, motor_strength=self.episode.motor_strength, body_of_pb=self._body_of_pb,
            pb_joint_names=[BODY_JOINT_NAMES[b] for b in self._body_of_pb], hip_yaw_pitch_pair=self._hyp_pair,
            compliance_rad_at_max_effort=self.compliance_rad_at_max_effort, period_s=self.period_s,
            robot=self.robot, episode=self.servo_episode)
        self.sensors = SensorSynthesis(
            u, self._sensor_rng, period_s=self.period_s, accelerometer_scale=self.accelerometer_scale,
            joint_sensing_offset_rad=self.episode.joint_sensing_offset_rad, body_of_pb=self._body_of_pb,
            hand_body=self._hand_body)
        self._max_velocity = np.array([spec[BODY_JOINT_NAMES[b]].max_velocity_radps for b in self._body_of_pb])
        self._position_gain = min(1.0, dt / JOINT_TIME_CONSTANT_S)
        n_motors = len(self._pb_joints)
        self._position_gains = [self._position_gain] * n_motors
        self._cap_motor_speeds()
        self._couple_hip_yaw_pitch()
        self._spawn(self.initial_joint_positions_rad)
        self.sim_time_s = 0.0
        self.tick = 0
        self._holds: list[int] = []
        self._next_push_s = self._draw_push_interval()
        self.pushes_applied = 0
        t_settle = time.perf_counter_ns()
        # Settle in the initial posture (not counted as episode time).
        for _ in range(int(round(SETTLE_S / self.period_s))):
            self.command_joints(self.initial_joint_positions_rad)
            self._apply_motors()
            self._substeps(apply_pushes=False)
            self.servos.update(np.array([s[3] for s in p.getJointStates(
                self.robot_id, self._pb_joints, physicsClientId=cid)]))
        self.sim_time_s = 0.0
        self.tick = 0
        self._start_x_m = float(self.torso_pose()[0][0])
        self.sensors.restart()
        self._update_sensors()
        self.tick_cost_ns = dict.fromkeys(self.tick_cost_ns, 0)
        self.build_cost_ns = {"floor": t_robot - t_floor, "robot": t_settle - t_robot,
                              "settle": time.perf_counter_ns() - t_settle}

    def _couple_hip_yaw_pitch(self) -> None:
        # One motor drives both HipYawPitch joints through a rigid linkage: a gear constraint
        # (ratio -1 in Bullet's convention makes the two joint angles equal) carries the left
        # motor's motion to the right joint, whose own motor is switched off.
        cid, rid = self.client_id, self.robot_id
        left, right = (self._pb_joints[k] for k in self._hyp_pair)
        gear = p.createConstraint(rid, left, rid, right, p.JOINT_GEAR, (1.0, 0.0, 0.0),
                                  (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), physicsClientId=cid)
        p.changeConstraint(gear, gearRatio=-1.0, maxForce=HIP_YAW_PITCH_LINK_MAX_FORCE, erp=0.5,
                           physicsClientId=cid)

    def _index_model(self) -> None:
        cid, rid = self.client_id, self.robot_id
        self._n_links = p.getNumJoints(rid, physicsClientId=cid)
        self.link_index = {params.ROOT_LINK: -1}
        self.joint_index = {}
        for j in range(self._n_links):
            info = p.getJointInfo(rid, j, physicsClientId=cid)
            self.link_index[info[12].decode()] = j
            if info[2] == p.JOINT_REVOLUTE:
                self.joint_index[info[1].decode()] = j
        model_joints = [n for n in BODY_JOINT_NAMES if n not in params.HAND_JOINTS]
        missing = set(model_joints) - set(self.joint_index)
        if missing:
            raise EndpointError(f"generated model lacks joints {sorted(missing)}")
        self._body_of_pb = np.array([JOINT_INDEX[n] for n in model_joints])
        self._pb_joints = [self.joint_index[n] for n in model_joints]
        self._hand_body = np.array([JOINT_INDEX[n] for n in params.HAND_JOINTS])
        self._sensed_links = [self.link_index[n] for n in (params.IMU_LINK, *params.FOOT_LINKS)]
        self._hyp_pair = np.array([model_joints.index("LHipYawPitch"), model_joints.index("RHipYawPitch")])

    def _spawn(self, q_body: np.ndarray) -> None:
        """Put the robot in posture ``q_body`` with both soles flat on the floor at the origin."""
        cid, rid = self.client_id, self.robot_id
        for b, j in zip(self._body_of_pb, self._pb_joints):
            p.resetJointState(rid, j, float(q_body[b]), 0.0, physicsClientId=cid)
        self._set_torso_pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
        # Tilt the torso so that the left sole is level (a posture with the torso leaning
        # forward still lands flat-footed); the sole keeps its yaw.
        sole_quat = p.getLinkState(rid, self.link_index["l_sole"], computeForwardKinematics=1,
                                   physicsClientId=cid)[5]
        yaw = p.getQuaternionFromEuler((0.0, 0.0, p.getEulerFromQuaternion(sole_quat)[2]))
        torso_quat = p.multiplyTransforms((0, 0, 0), yaw, (0, 0, 0), p.invertTransform((0, 0, 0), sole_quat)[1])[1]
        self._set_torso_pose((0.0, 0.0, 0.0), torso_quat)
        soles = [p.getLinkState(rid, self.link_index[s], computeForwardKinematics=1, physicsClientId=cid)
                 for s in params.SOLE_LINKS]
        # Torso height above the lower sole, on the highest carpet point under either foot
        # (the carpet is flat around the spawn point, so both feet land flat); that level
        # stance is then rotated with the floor about the origin (identity on a level floor).
        drop = -min(s[4][2] for s in soles)
        bump = max(self.floor.height_at(s[4][0], s[4][1]) - self.floor.plane_height_at(s[4][0], s[4][1])
                   for s in soles)
        position, torso_quat = p.multiplyTransforms((0.0, 0.0, 0.0), self.floor.orientation,
                                                    (0.0, 0.0, drop + bump + 1e-4), torso_quat)
        self._set_torso_pose(position, torso_quat)
        self._command = np.array(q_body, dtype=float)
        self.servos.reset(self._command)
        self.command_joints(q_body)

    def _set_torso_pose(self, position_m: tuple[float, ...], quat: tuple[float, ...]) -> None:
        pos, orn = p.multiplyTransforms(position_m, quat, *self._base_inertial_pose)
        p.resetBasePositionAndOrientation(self.robot_id, pos, orn, physicsClientId=self.client_id)
        p.resetBaseVelocity(self.robot_id, (0, 0, 0), (0, 0, 0), physicsClientId=self.client_id)

    @property
    def accelerometer_counts(self) -> np.ndarray:
        """The last frame's accelerometer in Nao V2 counts (int16, -128..127 for +-2 g)."""
        return self.sensors.accelerometer_counts if self.sensors is not None else np.zeros(3, dtype=np.int16)

    # ----------------------------------------------------------------- protocol
    def read_sensors(self) -> SensorFrame:
        t0 = time.perf_counter_ns()
        self._require()
        f = self._frame
        frame = SensorFrame(
            t_mono_ns=time.monotonic_ns(),
            accelerometer_mps2=f["acc"].copy(),
            gyroscope_radps=f["gyr"].copy(),
            torso_angle_rad=f["ang"].copy(),
            joint_positions_rad=f["q"].copy(),
            fsr_kg=f["fsr"].copy(),
        )
        self.tick_cost_ns["sensors"] += time.perf_counter_ns() - t0
        return frame

    def command_joints(self, targets_rad: np.ndarray) -> None:
        t0 = time.perf_counter_ns()
        self._require()
        targets = np.asarray(targets_rad, dtype=float)
        if targets.shape != (len(BODY_JOINT_NAMES),):
            raise ValueError(f"command must have shape ({len(BODY_JOINT_NAMES)},), got {targets.shape}")
        if not np.isfinite(targets).all():
            raise ValueError("command holds non-finite values")
        command = clamp_to_limits(targets)
        self._command = command
        self.servos.command(command)
        # The motors take the new targets at the start of the next physics step (step_tick).
        self.tick_cost_ns["actuation"] += time.perf_counter_ns() - t0

    def _cap_motor_speeds(self) -> None:
        # The speed cap is the one motor setting PyBullet's array call cannot carry; the motor
        # keeps it until it is set again, so it is set once per episode, joint by joint (the
        # targets and forces set here are replaced by the first _apply_motors, before any step).
        cid, rid = self.client_id, self.robot_id
        for j, speed in zip(self._pb_joints, self._max_velocity.tolist()):
            p.setJointMotorControl2(rid, j, p.POSITION_CONTROL, maxVelocity=speed, physicsClientId=cid)

    def _apply_motors(self) -> None:
        targets, caps = self.servos.drive_targets_rad().tolist(), self.servos.effort_caps_nm().tolist()
        if self.motor_log is not None:
            self.motor_log.append((targets, caps))
        self._set_motors(targets, caps)

    def _set_motors(self, targets_rad: list[float], caps_nm: list[float]) -> None:
        # Every motor's target and effort cap in one PyBullet call (the speed caps: _cap_motor_speeds);
        # the target velocity (0) and the velocity gain (1) are PyBullet's own defaults.
        p.setJointMotorControlArray(
            self.robot_id, self._pb_joints, p.POSITION_CONTROL, targetPositions=targets_rad, forces=caps_nm,
            positionGains=self._position_gains, physicsClientId=self.client_id,
        )

    def replay_motors(self, targets_rad: list[float], caps_nm: list[float]) -> None:
        """One control period of bare physics: the motors set to a tick's targets and caps as
        another copy of this world logged them (``motor_log``), then the substeps, and nothing
        else (no servo model, no sensors, no pushes). Replayed into a fresh copy of the same
        world, a push-free walk repeats bit for bit: ``mrmc bench sim``'s physics floor."""
        self._set_motors(targets_rad, caps_nm)
        cid = self.client_id
        for _ in range(self.substeps_per_tick):
            p.stepSimulation(physicsClientId=cid)
        self.tick += 1
        self.sim_time_s = self.tick * self.period_s

    def step_tick(self) -> None:
        """Advance one control period (``substeps_per_tick`` physics steps, pushes included)."""
        self._require()
        t0 = time.perf_counter_ns()
        self._apply_motors()
        t1 = time.perf_counter_ns()
        self._substeps(apply_pushes=True)
        costs = self.tick_cost_ns
        costs["actuation"] += t1 - t0
        costs["physics"] += time.perf_counter_ns() - t1
        self.tick += 1
        self.sim_time_s = self.tick * self.period_s
        self._update_sensors()

    def ground_truth(self) -> GroundTruth:
        self._require()
        pos, quat = self.torso_pose()
        rpy = np.array(p.getEulerFromQuaternion(quat))
        fallen, distance_m = self._fall_and_distance(pos, rpy)
        return GroundTruth(
            base_position_m=pos,
            base_rpy_rad=rpy,
            com_position_m=self.center_of_mass(),
            fallen=fallen,
            distance_walked_m=distance_m,
        )

    def walk_progress(self) -> tuple[bool, float]:
        """(fallen, distance walked in m) after the last step: the two facts of
        :meth:`ground_truth` an episode needs every tick, from the torso pose the step's sensors
        were synthesised from (no further read of the physics, and no whole-body centre of mass)."""
        self._require()
        return self._fall_and_distance(*self._sensed_torso)

    def _fall_and_distance(self, pos: Any, rpy: Any) -> tuple[bool, float]:
        # Height above the floor plane under the torso (on an inclined floor the world z drifts;
        # the carpet's millimetres do not matter for a fall).
        height = pos[2] - self.floor.plane_height_at(pos[0], pos[1])
        fallen = bool(height < FALLEN_TORSO_HEIGHT_M or abs(rpy[0]) > FALLEN_TILT_RAD or abs(rpy[1]) > FALLEN_TILT_RAD)
        return fallen, float(pos[0]) - self._start_x_m

    # ----------------------------------------------------------------- helpers for others
    def torso_pose(self) -> tuple[np.ndarray, tuple[float, float, float, float]]:
        """The torso frame's world position and quaternion (x, y, z, w) — ground truth."""
        self._require()
        pos, orn = p.getBasePositionAndOrientation(self.robot_id, physicsClientId=self.client_id)
        tpos, torn = p.multiplyTransforms(pos, orn, *self._torso_from_inertial)
        return np.array(tpos), tuple(torn)

    def link_pose(self, link: str) -> tuple[np.ndarray, tuple[float, float, float, float]]:
        """World pose of a model frame, e.g. ``l_sole``, ``r_sole``, ``CameraTop_frame``."""
        self._require()
        j = self.link_index[link]
        if j < 0:
            return self.torso_pose()
        state = p.getLinkState(self.robot_id, j, computeForwardKinematics=1, physicsClientId=self.client_id)
        return np.array(state[4]), tuple(state[5])

    def sole_poses(self) -> dict[str, tuple[np.ndarray, tuple[float, float, float, float]]]:
        """World poses of ``l_sole`` and ``r_sole`` (sole plane, under the ankle)."""
        return {s: self.link_pose(s) for s in params.SOLE_LINKS}

    def true_joint_positions_rad(self) -> np.ndarray:
        """Joint positions without sensing error (hands: their command) — ground truth."""
        self._require()
        states = p.getJointStates(self.robot_id, self._pb_joints, physicsClientId=self.client_id)
        q = self._command.copy()
        q[self._body_of_pb] = [s[0] for s in states]
        return q

    def last_command_rad(self) -> np.ndarray:
        """The last command after clamping and HipYawPitch mirroring."""
        return self._command.copy()

    def center_of_mass(self) -> np.ndarray:
        self._require()
        cid, rid = self.client_id, self.robot_id
        base = p.getBasePositionAndOrientation(rid, physicsClientId=cid)[0]
        links = p.getLinkStates(rid, list(range(self._n_links)), physicsClientId=cid)
        coms = np.array([base] + [s[0] for s in links])
        return (self._masses[:, None] * coms).sum(axis=0) / self._masses.sum()

    def total_mass_kg(self) -> float:
        return float(self._masses.sum())

    def hold_torso(self, position_m: tuple[float, float, float], rpy_rad: tuple[float, float, float]) -> None:
        """Fix the torso in the world at this pose (a robot held in the air, for tests)."""
        self._require()
        quat = p.getQuaternionFromEuler(rpy_rad)
        self._set_torso_pose(tuple(position_m), quat)
        com_pos, com_orn = p.multiplyTransforms(tuple(position_m), quat, *self._base_inertial_pose)
        c = p.createConstraint(self.robot_id, -1, -1, -1, p.JOINT_FIXED, (0, 0, 0), (0, 0, 0), com_pos,
                               childFrameOrientation=com_orn, physicsClientId=self.client_id)
        p.changeConstraint(c, maxForce=1e4, physicsClientId=self.client_id)
        self._holds.append(c)
        self.sensors.restart()
        self._update_sensors()

    def release_torso(self) -> None:
        for c in self._holds:
            p.removeConstraint(c, physicsClientId=self.client_id)
        self._holds = []

    # ----------------------------------------------------------------- internals
    def _draw_push_interval(self) -> float:
        mean = self.uncertainty.push_mean_interval_s
        if mean <= 0.0 or self.uncertainty.push_impulse_ns <= 0.0:
            return math.inf
        return float(self._push_rng.exponential(mean))

    def _substeps(self, *, apply_pushes: bool) -> None:
        cid = self.client_id
        dt = 1.0 / self.physics_hz
        t0 = self.sim_time_s
        for k in range(self.substeps_per_tick):
            if apply_pushes and t0 + k * dt >= self._next_push_s:
                self._push()
            if self.record_step_times:
                s = time.perf_counter_ns()
                p.stepSimulation(physicsClientId=cid)
                self.step_times_ns.append(time.perf_counter_ns() - s)
            else:
                p.stepSimulation(physicsClientId=cid)

    def _push(self) -> None:
        # One impulse spread over one substep, horizontal, at the torso's centre of mass.
        angle = float(self._push_rng.uniform(0.0, 2.0 * math.pi))
        force = self.uncertainty.push_impulse_ns * self.physics_hz
        com = p.getBasePositionAndOrientation(self.robot_id, physicsClientId=self.client_id)[0]
        p.applyExternalForce(self.robot_id, -1, (force * math.cos(angle), force * math.sin(angle), 0.0), com,
                             p.WORLD_FRAME, physicsClientId=self.client_id)
        self.pushes_applied += 1
        self._next_push_s += self._draw_push_interval()

    def _update_sensors(self) -> None:
        t0 = time.perf_counter_ns()
        cid, rid = self.client_id, self.robot_id
        position, orientation = p.getBasePositionAndOrientation(rid, physicsClientId=cid)
        torso_position, torso_quat = p.multiplyTransforms(position, orientation, *self._torso_from_inertial)
        # The IMU frame and the feet (for the FSRs) in one read of the links.
        imu, *feet = p.getLinkStates(rid, self._sensed_links, computeLinkVelocity=1, computeForwardKinematics=1,
                                     physicsClientId=cid)
        torso_rpy = p.getEulerFromQuaternion(torso_quat)
        roll, pitch, _ = torso_rpy
        # What walk_progress reads (the torso's world position and roll, pitch, yaw).
        self._sensed_torso = (torso_position, torso_rpy)
        states = p.getJointStates(rid, self._pb_joints, physicsClientId=cid)
        t1 = time.perf_counter_ns()
        self.servos.update(np.array([s[3] for s in states]))
        t2 = time.perf_counter_ns()
        self._frame = self.sensors.frame(
            torso_rotation=rotation(torso_quat), torso_rp_rad=(roll, pitch), imu_velocity_mps=np.array(imu[6]),
            torso_omega_radps=np.array(p.getBaseVelocity(rid, physicsClientId=cid)[1]),
            joint_positions_pb_rad=[s[0] for s in states], command_rad=self._command,
            actuation_offset_pb_rad=self.servos.offset_rad,
            fsr=fsr_kg(cid, rid, self.floor.body_id, self.link_index,
                       {foot: (s[4], s[5]) for foot, s in zip(params.FOOT_LINKS, feet)}))
        costs = self.tick_cost_ns
        costs["sensors"] += (t1 - t0) + (time.perf_counter_ns() - t2)
        costs["actuation"] += t2 - t1
