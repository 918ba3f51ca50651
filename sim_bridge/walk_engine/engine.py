"""ZmpWalkEngine: the robot's "existing walk algorithm" that the thesis treats as a black box.

Each 20 ms tick the engine advances a ZMP preview controller of the linear inverted pendulum
(lipm_preview) along the ZMP reference of a footstep plan (footsteps), places the torso so
the centre of mass follows the planned one, and solves the leg inverse kinematics (leg_ik)
for the planned sole poses. The stance hip gets a little extra roll during single support
(the usual hip-sag compensation of Nao walks). The arms hold a fixed pose (optionally
counter-swinging).

Optional sensor feedback closes a small loop around the plan: the torso angle's deviation
from its slow running mean and the gyroscope add to the ankle joints of both legs, as many
real Nao walks do. With the gains at zero the engine is open loop in joint space.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from robot_side.endpoints.protocol import SensorFrame
from robot_side.nao_model.body import BODY_JOINT_NAMES, JOINT_INDEX, clamp_to_limits
from sim_bridge.walk_engine.footsteps import FootstepPlan, GaitParams
from sim_bridge.walk_engine.leg_ik import leg_ik, leg_indices, rot_y
from sim_bridge.walk_engine.lipm_preview import LipmPreviewController, preview_gains

# NAOqi's "StandInit"-like arm pose; the arms hang beside the body, elbows bent.
DEFAULT_ARM_POSE_RAD: dict[str, float] = {
    "HeadYaw": 0.0,
    "HeadPitch": 0.0,
    "LShoulderPitch": 1.45,
    "LShoulderRoll": 0.2,
    "LElbowYaw": -1.2,
    "LElbowRoll": -0.5,
    "LWristYaw": 0.0,
    "LHand": 0.3,
    "RShoulderPitch": 1.45,
    "RShoulderRoll": -0.2,
    "RElbowYaw": 1.2,
    "RElbowRoll": 0.5,
    "RWristYaw": 0.0,
    "RHand": 0.3,
}


@dataclass(frozen=True)
class EngineParams:
    """The engine's parameters (recorded in a captured cycle's provenance).

    Attributes:
        gait: footstep timing and geometry.
        torso_height_m: height of the torso frame origin above the soles.
        com_in_torso_m: the whole-body centre of mass in the torso frame (standing); the
            torso is placed so this point follows the planned COM.
        torso_pitch_rad: constant forward lean of the torso.
        preview_s: preview horizon of the ZMP controller.
        q_error: weight of the ZMP error in the preview cost.
        r_jerk: weight of the COM jerk in the preview cost.
        arm_swing_rad: shoulder-pitch counter swing per metre of foot separation along x.
        hip_roll_compensation_rad: extra stance-leg hip roll during single support, against
            the sag of the loaded hip (the body tipping toward the swing leg).
        angle_gain_pitch: ankle pitch added per rad of torso pitch above its running mean.
        angle_gain_roll: ankle roll added per rad of torso roll above its running mean.
        gyro_gain_pitch: ankle pitch added per rad/s of pitch rate.
        gyro_gain_roll: ankle roll added per rad/s of roll rate.
        hip_gain_pitch: hip pitch added per rad of torso pitch above its running mean.
        hip_gain_roll: hip roll added per rad of torso roll above its running mean.
        angle_mean_time_s: time constant of the running mean the angle feedback compares to.
    """

    gait: GaitParams = field(default_factory=GaitParams)
    torso_height_m: float = 0.31
    # Measured on the simulated Nao standing in the engine's stand pose.
    com_in_torso_m: tuple[float, float, float] = (0.0125, 0.0, -0.049)
    torso_pitch_rad: float = 0.0
    preview_s: float = 1.6
    q_error: float = 1.0
    r_jerk: float = 1e-6
    arm_swing_rad: float = 0.0
    # Without it the loaded hip sags, the robot rocks on its sole edges and, on the uneven
    # carpet, settles into stepping out of phase with its sway (and walks backwards).
    hip_roll_compensation_rad: float = 0.12
    angle_gain_pitch: float = 0.0
    angle_gain_roll: float = 0.0
    gyro_gain_pitch: float = 0.0
    gyro_gain_roll: float = 0.0
    hip_gain_pitch: float = 0.0
    hip_gain_roll: float = 0.0
    angle_mean_time_s: float = 2.0

    @property
    def com_height_m(self) -> float:
        return self.torso_height_m + self.com_in_torso_m[2]

    def as_dict(self) -> dict:
        return asdict(self)

    def with_feedback(self, on: bool) -> EngineParams:
        """These parameters with the default sensor feedback gains, or with none."""
        if not on:
            return replace(self, **{k: 0.0 for k in FEEDBACK_GAINS})
        return replace(self, **FEEDBACK_GAINS)


# The engine's sensor feedback (``EngineParams().with_feedback(True)``), tuned against random
# pushes on the simulated Nao: larger gains (1.0 and up) made the walk worse, not better.
FEEDBACK_GAINS: dict[str, float] = {
    "angle_gain_pitch": 0.5,
    "angle_gain_roll": 0.5,
    "gyro_gain_pitch": 0.05,
    "gyro_gain_roll": 0.05,
    "hip_gain_pitch": 0.0,
    "hip_gain_roll": 0.0,
}


class ZmpWalkEngine:
    """One (26,) body-order joint command per 20 ms tick; a walk forward at constant speed."""

    def __init__(self, params: EngineParams | None = None) -> None:
        self.params = params or EngineParams()
        p = self.params
        self.plan = FootstepPlan(p.gait)
        self._preview_steps = max(1, int(round(p.preview_s / p.gait.period_s)))
        self._gains = preview_gains(
            dt_s=p.gait.period_s,
            com_height_m=p.com_height_m,
            preview_steps=self._preview_steps,
            q_error=p.q_error,
            r_jerk=p.r_jerk,
        )
        self._base = np.zeros(len(BODY_JOINT_NAMES))
        for name, value in DEFAULT_ARM_POSE_RAD.items():
            self._base[JOINT_INDEX[name]] = value
        self._r_torso = rot_y(p.torso_pitch_rad)
        self._legs = {side: leg_indices(side) for side in "LR"}
        self.reset()

    def reset(self) -> None:
        self._tick = 0
        self._lipm = LipmPreviewController(self._gains, self.plan.zmp_ref(0))
        self._angle_mean: np.ndarray | None = None

    @property
    def tick(self) -> int:
        """Ticks commanded so far."""
        return self._tick

    @property
    def cycle_ticks(self) -> int:
        return self.params.gait.cycle_ticks

    def phase(self, tick: int) -> int | None:
        """Walk-cycle phase of command ``tick`` (0 = start of single support left), None while starting."""
        k = tick - self.params.gait.walk_start_tick
        return None if k < 0 else k % self.cycle_ticks

    def _pose(self, com_xy: np.ndarray, tick: int) -> np.ndarray:
        p = self.params
        left, right, swing = self.plan.feet(tick)
        com = np.array([com_xy[0], com_xy[1], p.com_height_m])
        torso = com - self._r_torso @ np.asarray(p.com_in_torso_m)
        q = self._base.copy()
        for side, sole in (("L", left), ("R", right)):
            sole_in_torso = self._r_torso.T @ (sole - torso)
            q[self._legs[side]] = leg_ik(side, sole_in_torso, self._r_torso.T)
        if swing is not None and p.hip_roll_compensation_rad:
            # Raise the compensation over the single support and lower it again.
            ss = p.gait.step_ticks - p.gait.double_support_ticks
            k = (tick - p.gait.walk_start_tick) % p.gait.step_ticks
            amount = p.hip_roll_compensation_rad * np.sin(np.pi * (k + 1) / (ss + 1))
            stance = "L" if swing == 1 else "R"
            q[JOINT_INDEX[stance + "HipRoll"]] += amount if stance == "L" else -amount
        if p.arm_swing_rad:
            dx = left[0] - right[0]
            q[JOINT_INDEX["LShoulderPitch"]] += p.arm_swing_rad * dx
            q[JOINT_INDEX["RShoulderPitch"]] -= p.arm_swing_rad * dx
        return q

    def stand_pose_rad(self) -> np.ndarray:
        """The initial posture: both soles flat, COM above the midpoint of the feet."""
        return clamp_to_limits(self._pose(self.plan.zmp_ref(0), 0))

    def _feedback(self, q: np.ndarray, frame: SensorFrame) -> None:
        p = self.params
        angle = np.asarray(frame.torso_angle_rad, dtype=float)
        if self._angle_mean is None:
            self._angle_mean = angle.copy()
        alpha = p.gait.period_s / max(p.angle_mean_time_s, p.gait.period_s)
        self._angle_mean += alpha * (angle - self._angle_mean)
        err = angle - self._angle_mean
        gyro = np.asarray(frame.gyroscope_radps, dtype=float)
        d_pitch = p.angle_gain_pitch * err[1] + p.gyro_gain_pitch * gyro[1]
        d_roll = p.angle_gain_roll * err[0] + p.gyro_gain_roll * gyro[0]
        for side in "LR":
            q[JOINT_INDEX[side + "AnklePitch"]] += d_pitch
            q[JOINT_INDEX[side + "AnkleRoll"]] += d_roll
            q[JOINT_INDEX[side + "HipPitch"]] += p.hip_gain_pitch * err[1]
            q[JOINT_INDEX[side + "HipRoll"]] += p.hip_gain_roll * err[0]

    def step(self, frame: SensorFrame | None = None) -> np.ndarray:
        """The command for the current tick, then advance one tick."""
        k = self._tick
        n = self._preview_steps
        com_xy = self._lipm.step(self.plan.zmp_ref(k), self.plan.zmp_window(k + 1, n))
        q = self._pose(com_xy, k + 1)
        if frame is not None:
            self._feedback(q, frame)
        self._tick += 1
        return clamp_to_limits(q)

    def command(self, frame: SensorFrame, tick: int) -> np.ndarray:
        """Controller interface of the episode runner; the engine counts its own ticks."""
        return self.step(frame)
