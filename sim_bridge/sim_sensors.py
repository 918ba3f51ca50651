"""What the simulated Nao's sensors read, from the physics state: NAOqi units and signs, errors added.

The endpoint (``sim_bridge.sim_endpoint``) reads the true physics state once per tick and hands it
here; :class:`SensorSynthesis` turns it into a frame:

* accelerometer, m/s^2 in the torso frame, NAOqi's sign: gravity minus the frame's acceleration
  (the change of the IMU frame's velocity over the tick), so a Nao standing upright reads
  (0, 0, -9.81) and one leaning forward by theta reads +g sin(theta) on X; white noise; with the
  ``v2_counts`` scale quantised to the thesis's Nao V2 counts (-128..127 for +-2 g);
* gyroscope, rad/s in the torso frame, and AngleX/AngleY (torso roll, pitch), with white noise;
* joint positions as the encoders read them: calibrated with their servos (the held position minus
  the servo's actuation offset), plus the per-episode sensing offset and white noise; the hands
  report their last command;
* FSRs, kg: each foot's contact normal forces shared bilinearly among its four sensors
  (:func:`fsr_kg`).

Noise is drawn from the episode's own sensor stream in a fixed order, so that a seed repeats.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from robot_side.endpoints.protocol import STANDARD_GRAVITY_MPS2, v2_accelerometer_counts
from robot_side.nao_model import params
from sim_bridge.walk_uncertainty import UncertaintyConfig

GRAVITY_WORLD = np.array([0.0, 0.0, -STANDARD_GRAVITY_MPS2])
ACCELEROMETER_SCALES = ("mps2", "v2_counts")


def rotation(quat: tuple[float, ...]) -> np.ndarray:
    """The 3x3 rotation matrix of a quaternion (x, y, z, w)."""
    return np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)


class SensorSynthesis:
    """One episode's sensor model (see the module docstring)."""

    def __init__(self, config: UncertaintyConfig, rng: np.random.Generator, *, period_s: float,
                 accelerometer_scale: str, joint_sensing_offset_rad: np.ndarray, body_of_pb: np.ndarray,
                 hand_body: np.ndarray) -> None:
        self.config = config
        self.rng = rng
        self.period_s = float(period_s)
        self.accelerometer_scale = accelerometer_scale
        self.joint_sensing_offset_rad = joint_sensing_offset_rad
        self.body_of_pb = body_of_pb
        self.hand_body = hand_body
        self.previous_imu_velocity: np.ndarray | None = None
        self._accelerometer_mps2 = np.zeros(3)
        # The white noise of one frame in one draw: each reading's standard deviation where it is
        # on, in the order the readings take theirs (accelerometer, gyroscope, angles, joints).
        n_joints = len(joint_sensing_offset_rad)
        noise = [(name, std, n) for name, std, n in (
            ("acc", config.accelerometer_noise_std_mps2, 3), ("gyr", config.gyroscope_noise_std_radps, 3),
            ("ang", config.torso_angle_noise_std_rad, 2), ("q", config.joint_sensing_noise_std_rad, n_joints))
            if std]
        self._noise_std = np.concatenate([np.full(n, std) for _, std, n in noise]) if noise else None
        edges = np.cumsum([0] + [n for _, _, n in noise])
        self._noise_slices = {name: slice(int(a), int(b)) for (name, _, _), a, b in zip(noise, edges[:-1], edges[1:])}

    @property
    def accelerometer_counts(self) -> np.ndarray:
        """The last frame's accelerometer in Nao V2 counts (worked out when asked for)."""
        return v2_accelerometer_counts(self._accelerometer_mps2)

    def restart(self) -> None:
        """Forget the IMU's previous velocity (a held or respawned torso: no acceleration yet)."""
        self.previous_imu_velocity = None

    def frame(self, *, torso_rotation: np.ndarray, torso_rp_rad: tuple[float, float],
              imu_velocity_mps: np.ndarray, torso_omega_radps: np.ndarray, joint_positions_pb_rad: list[float],
              command_rad: np.ndarray, actuation_offset_pb_rad: np.ndarray, fsr: np.ndarray) -> dict[str, np.ndarray]:
        """This tick's readings from the true state."""
        rng, rot = self.rng, torso_rotation
        v = imu_velocity_mps
        if self.previous_imu_velocity is None:
            accel_world = np.zeros(3)
        else:
            accel_world = (v - self.previous_imu_velocity) / self.period_s
        self.previous_imu_velocity = v
        # NAOqi's sign: gravity minus acceleration, so upright at rest reads (0, 0, -g).
        acc = rot.T @ (GRAVITY_WORLD - accel_world)
        gyr = rot.T @ torso_omega_radps
        ang = np.array(torso_rp_rad)
        q = command_rad.copy()
        # rng.normal(0, std, n) is 0 + std * a standard normal draw, value for value.
        noise = None if self._noise_std is None else 0.0 + self._noise_std * rng.standard_normal(len(self._noise_std))
        at = self._noise_slices
        if "acc" in at:
            acc = acc + noise[at["acc"]]
        if "gyr" in at:
            gyr = gyr + noise[at["gyr"]]
        if "ang" in at:
            ang = ang + noise[at["ang"]]
        # The encoder is calibrated with its servo: it reads the held position minus the
        # actuation offset (as if the servo held its command), plus its own sensing error.
        q[self.body_of_pb] = np.array(joint_positions_pb_rad) - actuation_offset_pb_rad
        q = q + self.joint_sensing_offset_rad
        if "q" in at:
            q = q + noise[at["q"]]
        q[self.hand_body] = command_rad[self.hand_body]
        self._accelerometer_mps2 = acc
        if self.accelerometer_scale == "v2_counts":
            acc = v2_accelerometer_counts(acc).astype(float) * (2.0 * STANDARD_GRAVITY_MPS2 / 128.0)
        return {"acc": acc, "gyr": gyr, "ang": ang, "q": q, "fsr": fsr}


def _fsr_spans(foot: str) -> tuple[float, float, float, float]:
    """A foot's FSR rectangle in its frame: rear x, front - rear, right y, left - right."""
    (fl, fr, rl, rr) = params.FSR_XY_M[foot]
    x_front, x_rear = 0.5 * (fl[0] + fr[0]), 0.5 * (rl[0] + rr[0])
    y_left, y_right = 0.5 * (fl[1] + rl[1]), 0.5 * (fr[1] + rr[1])
    return x_rear, x_front - x_rear, y_right, y_left - y_right


FSR_SPANS = {foot: _fsr_spans(foot) for foot in params.FOOT_LINKS}


def fsr_kg(client_id: int, robot_id: int, floor_body_id: int, link_index: dict[str, int],
           foot_poses: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] | None = None) -> np.ndarray:
    """(8,) kg: the feet's contact normal forces, each shared bilinearly among its foot's four FSRs.

    ``foot_poses``: each foot link's world position and quaternion where the caller has just
    read them (None: read here). One contact query for the whole robot, each foot's contacts
    taken in the order it gives them; a handful of contacts a foot, so the arithmetic is on
    Python floats (the contact's position in the foot frame is ``rot.T @ d``, added up in
    numpy's order)."""
    out = [0.0] * 8
    contacts = p.getContactPoints(bodyA=robot_id, bodyB=floor_body_id, physicsClientId=client_id)
    for f, foot in enumerate(params.FOOT_LINKS):
        link = link_index[foot]
        mine = [c for c in contacts if c[3] == link]
        if not mine:
            continue
        if foot_poses is None:
            state = p.getLinkState(robot_id, link, computeForwardKinematics=1, physicsClientId=client_id)
            position, quat = state[4], state[5]
        else:
            position, quat = foot_poses[foot]
        ox, oy, oz = position
        r = p.getMatrixFromQuaternion(quat)  # row-major 3 x 3
        x_rear, x_span, y_right, y_span = FSR_SPANS[foot]
        s0 = s1 = s2 = s3 = 0.0
        for c in mine:
            force = c[9]
            if not force > 0.0:
                continue  # a contact pushing nothing adds 0.0 to sums that are >= 0: no change to any bit
            px, py, pz = c[5]
            dx, dy, dz = px - ox, py - oy, pz - oz
            local_x = (r[0] * dx + r[3] * dy) + r[6] * dz
            local_y = (r[1] * dx + r[4] * dy) + r[7] * dz
            a = min(1.0, max(0.0, (local_x - x_rear) / x_span))
            b = min(1.0, max(0.0, (local_y - y_right) / y_span))
            s0 += force * (a * b)
            s1 += force * (a * (1 - b))
            s2 += force * ((1 - a) * b)
            s3 += force * ((1 - a) * (1 - b))
        out[4 * f: 4 * f + 4] = (s0, s1, s2, s3)
    return np.array(out) / STANDARD_GRAVITY_MPS2
