"""The mesh-free Nao H25 V5's parameter table: links, joints, inertias, primitive shapes.

Kinematics (joint origins and axes) and inertias (masses, centres of mass, inertia tensors)
are derived from the ros-naoqi ``nao_description`` URDF for the V5 (BSD licence; its notice
is in ``LICENSE-nao-description.txt`` beside this file and must stay with this table).
They were extracted once by a small script and written out here, so the project depends
on no external file. Joint limits, efforts and velocities are NOT repeated here: they come
from :mod:`robot_side.nao_model.body`, the one joint table every endpoint shares.

What differs from the reference on purpose:

* The hands' ``LHand``/``RHand`` joints and the finger links are dropped; their (tiny)
  masses, and those of the FSR frames, are folded into the wrist and ankle links. The
  simulated endpoint still accepts and reports all 26 body joints.
* Only these frames are kept as massless fixed links: ``l_sole``/``r_sole`` (45.11 mm
  below the ankle), ``ImuTorsoAccelerometer_frame`` and the two camera frames.
* Geometry is ours: boxes, capsules and a sphere (see :data:`SHAPES`), visual = collision,
  with a few visual-only details. The reference's meshes are not used (their licence
  forbids it).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import pi


@dataclass(frozen=True)
class Inertial:
    """A link's mass properties in its own frame (the inertial frame is not rotated)."""

    mass_kg: float
    com_m: tuple[float, float, float]
    # ixx, ixy, ixz, iyy, iyz, izz about the centre of mass.
    inertia_kgm2: tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class LinkSpec:
    """One link and the joint that attaches it to its parent (``None`` for the torso root)."""

    name: str
    parent: str | None
    joint: str | None
    joint_type: str
    origin_xyz_m: tuple[float, float, float]
    origin_rpy_rad: tuple[float, float, float]
    axis: tuple[float, float, float]
    inertial: Inertial | None


@dataclass(frozen=True)
class Shape:
    """A primitive on a link: ``box`` (size = x, y, z), ``capsule``/``cylinder`` (radius,
    length along the shape's z), ``sphere`` (radius,). ``collide=False`` is visual only."""

    kind: str
    size: tuple[float, ...]
    xyz_m: tuple[float, float, float]
    rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.9, 0.9, 0.9, 1.0)
    collide: bool = True


# Generated from naoV50.urdf (see the module docstring); parents come before children.
LINKS: tuple[LinkSpec, ...] = (
    LinkSpec('torso', parent=None, joint=None, joint_type='fixed',
             origin_xyz_m=(0, 0, 0), origin_rpy_rad=(0, 0, 0), axis=(0, 0, 0),
             inertial=Inertial(mass_kg=1.04956, com_m=(-0.00413, 0.0, 0.04342),
                               inertia_kgm2=(0.00308361, 1.43116e-05, -3.30211e-05, 0.0028835, -2.70793e-05, 0.0015924))),
    LinkSpec('Neck', parent='torso', joint='HeadYaw', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, 0.1265), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0),
             inertial=Inertial(mass_kg=0.07842, com_m=(-1e-05, 0.0, -0.02742),
                               inertia_kgm2=(1.60324e-05, 1.57e-09, 3.16276e-09, 1.70394e-05, -5.295e-08, 5.53372e-06))),
    LinkSpec('Head', parent='Neck', joint='HeadPitch', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0),
             inertial=Inertial(mass_kg=0.60533, com_m=(-0.00112, 0.0, 0.05258),
                               inertia_kgm2=(0.000957766, 8.78814e-06, 5.33702e-06, 0.000816836, -2.99579e-05, 0.000984976))),
    LinkSpec('LShoulder', parent='torso', joint='LShoulderPitch', joint_type='revolute',
             origin_xyz_m=(0.0, 0.098, 0.1), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0),
             inertial=Inertial(mass_kg=0.09304, com_m=(-0.00165, -0.02663, 0.00014),
                               inertia_kgm2=(1.83025e-05, 2.06011e-06, 1.88776e-09, 1.39005e-05, -3.66592e-07, 2.01862e-05))),
    LinkSpec('LBicep', parent='LShoulder', joint='LShoulderRoll', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0),
             inertial=Inertial(mass_kg=0.15777, com_m=(0.02455, 0.00563, 0.0033),
                               inertia_kgm2=(8.7181e-05, -2.53381e-05, -1.4213e-05, 0.000274712, 4.71439e-07, 0.000241812))),
    LinkSpec('LElbow', parent='LBicep', joint='LElbowYaw', joint_type='revolute',
             origin_xyz_m=(0.105, 0.015, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(1.0, 0.0, 0.0),
             inertial=Inertial(mass_kg=0.06483, com_m=(-0.02744, 0.0, -0.00014),
                               inertia_kgm2=(5.59588e-06, 4.21e-09, 2.92241e-07, 2.66179e-05, -1.84e-09, 2.76294e-05))),
    LinkSpec('LForeArm', parent='LElbow', joint='LElbowRoll', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0),
             inertial=Inertial(mass_kg=0.07761, com_m=(0.02556, 0.00281, 0.00076),
                               inertia_kgm2=(2.46746e-05, 3.23152e-06, 1.58221e-06, 3.83837e-05, 1.39194e-07, 3.59708e-05))),
    LinkSpec('l_wrist', parent='LForeArm', joint='LWristYaw', joint_type='revolute',
             origin_xyz_m=(0.05595, 0.0, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(1.0, 0.0, 0.0),
             inertial=Inertial(mass_kg=0.185348, com_m=(0.03434, -0.00088, 0.00308),
                               inertia_kgm2=(6.86477e-05, 1.15465e-07, -2.87254e-06, 0.000135756, 2.67539e-06, 0.000133228))),
    LinkSpec('RShoulder', parent='torso', joint='RShoulderPitch', joint_type='revolute',
             origin_xyz_m=(0.0, -0.098, 0.1), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0),
             inertial=Inertial(mass_kg=0.09304, com_m=(-0.00165, 0.02663, 0.00014),
                               inertia_kgm2=(1.83025e-05, -2.06011e-06, 1.88776e-09, 1.39005e-05, 3.66592e-07, 2.01862e-05))),
    LinkSpec('RBicep', parent='RShoulder', joint='RShoulderRoll', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0),
             inertial=Inertial(mass_kg=0.15777, com_m=(0.02455, -0.00563, 0.0033),
                               inertia_kgm2=(0.000103401, 5.48849e-05, -1.32643e-05, 0.00027077, 9.16707e-06, 0.000254529))),
    LinkSpec('RElbow', parent='RBicep', joint='RElbowYaw', joint_type='revolute',
             origin_xyz_m=(0.105, -0.015, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(1.0, 0.0, 0.0),
             inertial=Inertial(mass_kg=0.06483, com_m=(-0.02744, 0.0, -0.00014),
                               inertia_kgm2=(5.59588e-06, 4.21e-09, 2.92241e-07, 2.66179e-05, -1.84e-09, 2.76294e-05))),
    LinkSpec('RForeArm', parent='RElbow', joint='RElbowRoll', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0),
             inertial=Inertial(mass_kg=0.07761, com_m=(0.02556, -0.00281, 0.00076),
                               inertia_kgm2=(2.47331e-05, -3.2418e-06, 9.06451e-07, 3.84719e-05, -1.38804e-07, 3.59319e-05))),
    LinkSpec('r_wrist', parent='RForeArm', joint='RWristYaw', joint_type='revolute',
             origin_xyz_m=(0.05595, 0.0, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(1.0, 0.0, 0.0),
             inertial=Inertial(mass_kg=0.185348, com_m=(0.03434, 0.00088, 0.00308),
                               inertia_kgm2=(6.86477e-05, 1.13165e-05, -2.87254e-06, 0.000135756, 3.68003e-06, 0.000133228))),
    LinkSpec('LPelvis', parent='torso', joint='LHipYawPitch', joint_type='revolute',
             origin_xyz_m=(0.0, 0.05, -0.085), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 0.707106, -0.707106),
             inertial=Inertial(mass_kg=0.06981, com_m=(-0.00781, -0.01114, 0.02661),
                               inertia_kgm2=(2.3407e-05, 1.07922e-06, -1.76003e-06, 4.76355e-05, 2.76058e-06, 4.97021e-05))),
    LinkSpec('LHip', parent='LPelvis', joint='LHipRoll', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(1.0, 0.0, 0.0),
             inertial=Inertial(mass_kg=0.14053, com_m=(-0.01549, 0.00029, -0.00515),
                               inertia_kgm2=(2.38445e-05, -6.53605e-07, 7.12893e-06, 6.08246e-05, -2.14072e-07, 5.43691e-05))),
    LinkSpec('LThigh', parent='LHip', joint='LHipPitch', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0),
             inertial=Inertial(mass_kg=0.38968, com_m=(0.00138, 0.00221, -0.05373),
                               inertia_kgm2=(0.000509844, 2.11296e-06, 5.64129e-05, 0.000465358, -7.91029e-06, 0.000301098))),
    LinkSpec('LTibia', parent='LThigh', joint='LKneePitch', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, -0.1), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0),
             inertial=Inertial(mass_kg=0.30142, com_m=(0.00453, 0.00225, -0.04936),
                               inertia_kgm2=(0.000446171, 3.70584e-06, -3.09008e-05, 0.000388084, 6.01953e-06, 0.000185516))),
    LinkSpec('LAnklePitch', parent='LTibia', joint='LAnklePitch', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, -0.1029), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0),
             inertial=Inertial(mass_kg=0.13416, com_m=(0.00045, 0.00029, 0.00685),
                               inertia_kgm2=(3.22034e-05, -8.83212e-09, 4.27549e-06, 6.7943e-05, 2.84849e-07, 5.48269e-05))),
    LinkSpec('l_ankle', parent='LAnklePitch', joint='LAnkleRoll', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(1.0, 0.0, 0.0),
             inertial=Inertial(mass_kg=0.171848, com_m=(0.02542, 0.0033, -0.03239),
                               inertia_kgm2=(8.72911e-05, 8.71925e-06, -2.10563e-06, 0.000353024, 3.73459e-07, 0.000412846))),
    LinkSpec('RPelvis', parent='torso', joint='RHipYawPitch', joint_type='revolute',
             origin_xyz_m=(0.0, -0.05, -0.085), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 0.707106, 0.707106),
             inertial=Inertial(mass_kg=0.06981, com_m=(-0.00781, 0.01114, 0.02661),
                               inertia_kgm2=(3.18766e-05, -1.07152e-06, -1.77295e-06, 5.18361e-05, -7.00664e-06, 5.39657e-05))),
    LinkSpec('RHip', parent='RPelvis', joint='RHipRoll', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(1.0, 0.0, 0.0),
             inertial=Inertial(mass_kg=0.14053, com_m=(-0.01549, -0.00029, -0.00515),
                               inertia_kgm2=(2.38475e-05, 6.12085e-07, 7.10235e-06, 6.0824e-05, 2.12392e-07, 5.43727e-05))),
    LinkSpec('RThigh', parent='RHip', joint='RHipPitch', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0),
             inertial=Inertial(mass_kg=0.38968, com_m=(0.00138, -0.00221, -0.05373),
                               inertia_kgm2=(0.000510607, -2.02799e-06, 5.69893e-05, 0.0004665, 7.09563e-06, 0.000301333))),
    LinkSpec('RTibia', parent='RThigh', joint='RKneePitch', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, -0.1), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0),
             inertial=Inertial(mass_kg=0.30142, com_m=(0.00453, -0.00225, -0.04936),
                               inertia_kgm2=(0.000446921, -3.96872e-06, -3.94009e-05, 0.000387711, -5.00034e-06, 0.000183741))),
    LinkSpec('RAnklePitch', parent='RTibia', joint='RAnklePitch', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, -0.1029), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0),
             inertial=Inertial(mass_kg=0.13416, com_m=(0.00045, -0.00029, 0.00685),
                               inertia_kgm2=(3.22017e-05, 4.68321e-08, 4.28821e-06, 6.79885e-05, -2.71089e-07, 5.48747e-05))),
    LinkSpec('r_ankle', parent='RAnklePitch', joint='RAnkleRoll', joint_type='revolute',
             origin_xyz_m=(0.0, 0.0, 0.0), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(1.0, 0.0, 0.0),
             inertial=Inertial(mass_kg=0.171848, com_m=(0.02542, -0.0033, -0.03239),
                               inertia_kgm2=(8.71513e-05, -8.53992e-06, -2.35184e-06, 0.000352156, -4.81708e-07, 0.000412125))),
    LinkSpec('l_sole', parent='l_ankle', joint='l_sole_joint', joint_type='fixed',
             origin_xyz_m=(0.0, 0.0, -0.04511), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 0.0),
             inertial=None),
    LinkSpec('r_sole', parent='r_ankle', joint='r_sole_joint', joint_type='fixed',
             origin_xyz_m=(0.0, 0.0, -0.04511), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 0.0),
             inertial=None),
    LinkSpec('ImuTorsoAccelerometer_frame', parent='torso', joint='ImuTorsoAccelerometer_frame_joint', joint_type='fixed',
             origin_xyz_m=(-0.008, 0.00606, 0.027), origin_rpy_rad=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 0.0),
             inertial=None),
    LinkSpec('CameraTop_frame', parent='Head', joint='CameraTop_frame_joint', joint_type='fixed',
             origin_xyz_m=(0.05871, 0.0, 0.06364), origin_rpy_rad=(0.0, 0.0209435, 0.0), axis=(0.0, 0.0, 0.0),
             inertial=None),
    LinkSpec('CameraBottom_frame', parent='Head', joint='CameraBottom_frame_joint', joint_type='fixed',
             origin_xyz_m=(0.05071, 0.0, 0.01774), origin_rpy_rad=(0.0, 0.692896, 0.0), axis=(0.0, 0.0, 0.0),
             inertial=None),
)


LINK_NAMES: tuple[str, ...] = tuple(link.name for link in LINKS)
LINK_BY_NAME: dict[str, LinkSpec] = {link.name: link for link in LINKS}
ROOT_LINK = "torso"
SOLE_LINKS = ("l_sole", "r_sole")
FOOT_LINKS = ("l_ankle", "r_ankle")
IMU_LINK = "ImuTorsoAccelerometer_frame"
CAMERA_LINKS = ("CameraTop_frame", "CameraBottom_frame")
# Joints the model has as revolute joints: all of BODY_JOINT_NAMES except the two hands.
HAND_JOINTS = ("LHand", "RHand")

# The foot sole: a 0.16 x 0.08 m box whose bottom face is the sole plane, 45.11 mm below
# the ankle. Centred between the FSRs in x; shifted 3.4 mm outwards as the FSRs are.
SOLE_LENGTH_M = 0.16
SOLE_WIDTH_M = 0.08
SOLE_THICKNESS_M = 0.02
SOLE_DEPTH_BELOW_ANKLE_M = 0.04511
SOLE_CENTER_X_M = 0.02
SOLE_CENTER_Y_OUTWARD_M = 0.0034

# FSR positions in the ankle link frame (x, y), NAOqi order FrontLeft, FrontRight,
# RearLeft, RearRight; from the reference's FSR frames (all 45.11 mm below the ankle).
FSR_XY_M: dict[str, tuple[tuple[float, float], ...]] = {
    "l_ankle": ((0.07025, 0.0299), (0.07025, -0.0231), (-0.03025, 0.0299), (-0.02965, -0.0191)),
    "r_ankle": ((0.07025, 0.0231), (0.07025, -0.0299), (-0.03025, 0.0191), (-0.02965, -0.0299)),
}

WHITE = (0.93, 0.93, 0.93, 1.0)
GREY = (0.55, 0.56, 0.60, 1.0)
DARK = (0.20, 0.21, 0.24, 1.0)
ORANGE = (0.96, 0.52, 0.12, 1.0)
EYE = (0.15, 0.35, 0.85, 1.0)

_ALONG_X = (0.0, pi / 2, 0.0)
_sole_z = -SOLE_DEPTH_BELOW_ANKLE_M + SOLE_THICKNESS_M / 2


def _foot(side: float) -> tuple[Shape, ...]:
    return (
        Shape("box", (SOLE_LENGTH_M, SOLE_WIDTH_M, SOLE_THICKNESS_M),
              (SOLE_CENTER_X_M, side * SOLE_CENTER_Y_OUTWARD_M, _sole_z), rgba=GREY),
        Shape("box", (0.10, 0.065, 0.028), (0.015, side * SOLE_CENTER_Y_OUTWARD_M, -0.021),
              rgba=WHITE, collide=False),
    )


def _arm(side: float) -> dict[str, tuple[Shape, ...]]:
    p = "L" if side > 0 else "R"
    w = "l" if side > 0 else "r"
    return {
        f"{p}Shoulder": (Shape("sphere", (0.026,), (0.0, 0.0, 0.0), rgba=GREY, collide=False),),
        f"{p}Bicep": (Shape("capsule", (0.024, 0.06), (0.05, side * 0.008, 0.0), _ALONG_X, WHITE),),
        f"{p}ForeArm": (Shape("capsule", (0.021, 0.03), (0.028, 0.0, 0.0), _ALONG_X, WHITE),),
        f"{w}_wrist": (Shape("box", (0.075, 0.035, 0.05), (0.045, 0.0, -0.006), rgba=GREY),),
    }


def _leg(side: float) -> dict[str, tuple[Shape, ...]]:
    p = "L" if side > 0 else "R"
    a = "l" if side > 0 else "r"
    return {
        f"{p}Hip": (Shape("sphere", (0.03,), (0.0, 0.0, 0.0), rgba=GREY, collide=False),),
        f"{p}Thigh": (Shape("capsule", (0.033, 0.04), (0.0, 0.0, -0.05), rgba=WHITE),),
        f"{p}Tibia": (Shape("capsule", (0.028, 0.05), (0.0, 0.0, -0.052), rgba=ORANGE),),
        f"{a}_ankle": _foot(side),
    }


# Per-link primitives (link frame). Links without an entry have no geometry.
SHAPES: dict[str, tuple[Shape, ...]] = {
    "torso": (
        Shape("box", (0.08, 0.11, 0.165), (-0.008, 0.0, 0.035), rgba=WHITE),
        Shape("box", (0.02, 0.06, 0.05), (0.03, 0.0, 0.06), rgba=GREY, collide=False),
    ),
    "Head": (
        Shape("sphere", (0.062,), (-0.005, 0.0, 0.058), rgba=WHITE),
        Shape("sphere", (0.012,), (0.05, 0.025, 0.064), rgba=EYE, collide=False),
        Shape("sphere", (0.012,), (0.05, -0.025, 0.064), rgba=EYE, collide=False),
        # The orange "ear" discs of a V5.
        Shape("cylinder", (0.034, 0.01), (-0.008, 0.058, 0.058), (pi / 2, 0.0, 0.0), ORANGE, False),
        Shape("cylinder", (0.034, 0.01), (-0.008, -0.058, 0.058), (pi / 2, 0.0, 0.0), ORANGE, False),
    ),
    "Neck": (Shape("cylinder", (0.016, 0.03), (0.0, 0.0, -0.012), rgba=DARK, collide=False),),
    **_arm(+1.0),
    **_arm(-1.0),
    **_leg(+1.0),
    **_leg(-1.0),
}


def total_mass_kg() -> float:
    """Sum of the table's link masses (the Nao V5: 5.305 kg)."""
    return sum(link.inertial.mass_kg for link in LINKS if link.inertial is not None)
