"""The Nao H25 V5 joint table every endpoint shares: NAOqi names, order, limits.

The numbers are derived from the ros-naoqi ``nao_description`` URDF (BSD licence; its
notice is in ``LICENSE-nao-description.txt`` beside this file and must stay with it).
The order is NAOqi's ``ALMotion.getBodyNames("Body")`` order for a V5 with hands.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class JointSpec:
    """One actuated joint as NAOqi names it, with its position, speed and torque limits."""

    name: str
    lower_rad: float
    upper_rad: float
    max_velocity_radps: float
    max_effort_nm: float


BODY_JOINTS: tuple[JointSpec, ...] = (
    JointSpec("HeadYaw", lower_rad=-2.08567, upper_rad=2.08567, max_velocity_radps=8.26797, max_effort_nm=1.547),
    JointSpec("HeadPitch", lower_rad=-0.671952, upper_rad=0.514872, max_velocity_radps=7.19407, max_effort_nm=1.532),
    JointSpec("LShoulderPitch", lower_rad=-2.08567, upper_rad=2.08567, max_velocity_radps=8.26797, max_effort_nm=1.329),
    JointSpec("LShoulderRoll", lower_rad=-0.314159, upper_rad=1.32645, max_velocity_radps=7.19407, max_effort_nm=1.7835),
    JointSpec("LElbowYaw", lower_rad=-2.08567, upper_rad=2.08567, max_velocity_radps=8.26797, max_effort_nm=1.547),
    JointSpec("LElbowRoll", lower_rad=-1.54462, upper_rad=-0.0349066, max_velocity_radps=7.19407, max_effort_nm=1.532),
    JointSpec("LWristYaw", lower_rad=-1.82387, upper_rad=1.82387, max_velocity_radps=24.6229, max_effort_nm=0.4075),
    JointSpec("LHand", lower_rad=0.0, upper_rad=1.0, max_velocity_radps=8.33, max_effort_nm=0.292),
    JointSpec("LHipYawPitch", lower_rad=-1.14529, upper_rad=0.740718, max_velocity_radps=4.16174, max_effort_nm=3.348),
    JointSpec("LHipRoll", lower_rad=-0.379435, upper_rad=0.79046, max_velocity_radps=4.16174, max_effort_nm=3.348),
    JointSpec("LHipPitch", lower_rad=-1.53589, upper_rad=0.48398, max_velocity_radps=6.40239, max_effort_nm=3.023),
    JointSpec("LKneePitch", lower_rad=-0.0923279, upper_rad=2.11255, max_velocity_radps=6.40239, max_effort_nm=3.023),
    JointSpec("LAnklePitch", lower_rad=-1.18944, upper_rad=0.922581, max_velocity_radps=6.40239, max_effort_nm=3.023),
    JointSpec("LAnkleRoll", lower_rad=-0.397761, upper_rad=0.768992, max_velocity_radps=4.16174, max_effort_nm=3.348),
    JointSpec("RHipYawPitch", lower_rad=-1.14529, upper_rad=0.740718, max_velocity_radps=4.16174, max_effort_nm=3.348),
    JointSpec("RHipRoll", lower_rad=-0.79046, upper_rad=0.379435, max_velocity_radps=4.16174, max_effort_nm=3.348),
    JointSpec("RHipPitch", lower_rad=-1.53589, upper_rad=0.48398, max_velocity_radps=6.40239, max_effort_nm=3.0226),
    JointSpec("RKneePitch", lower_rad=-0.0923279, upper_rad=2.11255, max_velocity_radps=6.40239, max_effort_nm=3.0226),
    JointSpec("RAnklePitch", lower_rad=-1.1863, upper_rad=0.932006, max_velocity_radps=6.40239, max_effort_nm=3.0226),
    JointSpec("RAnkleRoll", lower_rad=-0.768992, upper_rad=0.397761, max_velocity_radps=4.16174, max_effort_nm=3.348),
    JointSpec("RShoulderPitch", lower_rad=-2.08567, upper_rad=2.08567, max_velocity_radps=8.26797, max_effort_nm=1.329),
    JointSpec("RShoulderRoll", lower_rad=-1.32645, upper_rad=0.314159, max_velocity_radps=7.19407, max_effort_nm=1.783),
    JointSpec("RElbowYaw", lower_rad=-2.08567, upper_rad=2.08567, max_velocity_radps=8.26797, max_effort_nm=1.547),
    JointSpec("RElbowRoll", lower_rad=0.0349066, upper_rad=1.54462, max_velocity_radps=7.19407, max_effort_nm=1.532),
    JointSpec("RWristYaw", lower_rad=-1.82387, upper_rad=1.82387, max_velocity_radps=24.6229, max_effort_nm=0.4075),
    JointSpec("RHand", lower_rad=0.0, upper_rad=1.0, max_velocity_radps=8.33, max_effort_nm=0.292),
)

BODY_JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in BODY_JOINTS)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(BODY_JOINT_NAMES)}

LOWER_RAD = np.array([j.lower_rad for j in BODY_JOINTS])
UPPER_RAD = np.array([j.upper_rad for j in BODY_JOINTS])
MAX_VELOCITY_RADPS = np.array([j.max_velocity_radps for j in BODY_JOINTS])

# LHipYawPitch and RHipYawPitch are one motor on the real robot; NAOqi follows the left one.
HIP_YAW_PITCH_MASTER = "LHipYawPitch"
HIP_YAW_PITCH_SLAVE = "RHipYawPitch"

# Published leg geometry (m), used by kinematics on both sides.
HIP_OFFSET_Y_M = 0.050
HIP_OFFSET_Z_M = 0.085
THIGH_LENGTH_M = 0.100
TIBIA_LENGTH_M = 0.1029
FOOT_HEIGHT_M = 0.04511
TOTAL_MASS_KG = 5.305


def clamp_to_limits(targets_rad: np.ndarray) -> np.ndarray:
    """Clip a body-order command to the joint limits and mirror HipYawPitch."""
    out = np.clip(targets_rad, LOWER_RAD, UPPER_RAD)
    out[JOINT_INDEX[HIP_YAW_PITCH_SLAVE]] = out[JOINT_INDEX[HIP_YAW_PITCH_MASTER]]
    return out
