"""The simulated Nao's servos: from a joint command to the target and effort PyBullet's motors get.

One :class:`ServoActuation` per episode, arrays in the model's motor order (``pb`` order, the
hands are not motors). What a Nao servo does between ALMotion's command and the joint
(thesis 4.1, fig. 4.2: the stance ankle diverging from its command under the body's weight):

* gear play (``joint_backlash_rad``): the output follows the command only once the command
  has moved back across the dead band;
* calibration (per robot, ``actuation_offset_std_rad``): the servo holds ``command + offset``;
* sag: a Nao servo is a P controller, so holding torque tau costs an error tau / Kp, with Kp
  set so that the joint's full effort costs ``compliance_rad_at_max_effort``; low-passed so
  that the load feedback through the contacts does not ring;
* load-reversal play of the roll joints (``roll_backlash_rad``): the output sits half the play
  on the side the load pushes it to, so it clunks across when the weight changes feet;
* heating (``heating_*``): each winding's warmth above ambient follows its squared load with
  a time constant of tens of seconds; stiffness and the effort cap fall with warmth;
* softer roll servos (per robot, ``roll_compliance_factor``): the hip and ankle rolls sag that
  many times more per unit of load;
* effort caps: rated effort times the episode's motor strength, the robot's side strength and
  the battery, minus the thermal limit.

With every servo source off the arithmetic is the previous endpoint's, operation for
operation, so the ``pushes`` world gives bit-identical episodes.
"""

from __future__ import annotations

import numpy as np

from sim_bridge.walk_uncertainty import RobotDraw, ServoEpisodeDraw, UncertaintyConfig

# Per-tick low-pass on the sag (time constant ~0.2 s): faster, the load feedback through the
# contacts rings (at 0.5 a standing Nao shuffles round on its feet); the fast lag is the
# motor's own first-order response.
SAG_FILTER = 0.1
# The roll joints' play is crossed over this fraction of the rated effort (a soft switch, so
# the output does not chatter while the load hovers around zero).
ROLL_PLAY_CROSSOVER = 0.05
# The thermal limit never takes a servo below this fraction of its cap.
MIN_EFFORT_FRACTION = 0.3


class ServoActuation:
    """The servo model of one episode (see the module docstring)."""

    def __init__(self, config: UncertaintyConfig, *, rated_effort_nm: np.ndarray, motor_strength: np.ndarray,
                 body_of_pb: np.ndarray, pb_joint_names: list[str], hip_yaw_pitch_pair: np.ndarray,
                 compliance_rad_at_max_effort: float, period_s: float, robot: RobotDraw,
                 episode: ServoEpisodeDraw) -> None:
        self.config = config
        self.body_of_pb = body_of_pb
        self.hip_yaw_pitch_pair = hip_yaw_pitch_pair
        self.compliance_rad_at_max_effort = float(compliance_rad_at_max_effort)
        self.period_s = float(period_s)
        self.servo_model = config.has_servo_model
        self.max_force = rated_effort_nm * motor_strength[body_of_pb]
        self.offset_rad = np.zeros(len(body_of_pb))
        self.roll_play_rad = np.zeros(len(body_of_pb))
        # Softer roll servos (per robot): a factor on their compliance, None where all are as rated.
        self.compliance_factor: np.ndarray | None = None
        if self.servo_model:
            left = np.array([n.startswith("L") and _is_leg(n) for n in pb_joint_names])
            right = np.array([n.startswith("R") and _is_leg(n) for n in pb_joint_names])
            side = np.where(left, robot.side_strength[0], np.where(right, robot.side_strength[1], 1.0))
            self.max_force = self.max_force * side * episode.battery_factor
            self.offset_rad = robot.actuation_offset_rad[body_of_pb].copy()
            roll = np.array([n.endswith(("HipRoll", "AnkleRoll")) for n in pb_joint_names])
            self.roll_play_rad = np.where(roll, episode.roll_backlash_rad, 0.0)
            if config.roll_compliance_factor != 1.0:
                self.compliance_factor = np.where(roll, config.roll_compliance_factor, 1.0)
            # The right HipYawPitch follows the left through the linkage: one offset for both.
            self.offset_rad[hip_yaw_pitch_pair] = self.offset_rad[hip_yaw_pitch_pair[0]]
        self.warmth_k = np.full(len(body_of_pb), float(episode.initial_warmth_k))
        # update()'s constants, worked out once (the same values it used to compute every tick).
        self._roll_play = self.servo_model and bool(np.any(self.roll_play_rad))
        self._half_roll_play_rad = 0.5 * self.roll_play_rad
        self._roll_play_crossover_nm = ROLL_PLAY_CROSSOVER * self.max_force
        self._heating = self.servo_model and bool(config.heating_rise_at_max_effort_k)
        self._heating_rate = self.period_s / config.heating_time_constant_s
        self._hip_yaw_pitch = (int(hip_yaw_pitch_pair[0]), int(hip_yaw_pitch_pair[1]))
        self.gear_rad = np.zeros(len(motor_strength))
        self.sag_rad = np.zeros(len(body_of_pb))

    def reset(self, q_body: np.ndarray) -> None:
        """The episode's start: the gear where the joints are, no sag."""
        self.gear_rad = np.array(q_body, dtype=float)
        self.sag_rad = np.zeros(len(self.body_of_pb))

    def command(self, command_body: np.ndarray) -> None:
        """Take a clamped body-order command through the gear play."""
        b = self.config.joint_backlash_rad
        if b > 0.0:
            # Gear play: the output moves only once the command has crossed the dead band.
            half = 0.5 * b
            d = command_body - self.gear_rad
            self.gear_rad = np.where(d > half, command_body - half,
                                     np.where(d < -half, command_body + half, self.gear_rad))
        else:
            self.gear_rad = command_body

    def drive_targets_rad(self) -> np.ndarray:
        """Each motor's position target: the (backlashed) command, minus the sag its load causes,
        plus the robot's calibration error."""
        drive = self.gear_rad[self.body_of_pb] + self.sag_rad
        if self.servo_model:
            drive = drive + self.offset_rad
        return drive

    def effort_caps_nm(self) -> np.ndarray:
        """Each motor's force cap now (the right HipYawPitch has none: the linkage drives it)."""
        if self.servo_model and self.config.effort_loss_per_k:
            caps = self.max_force * np.maximum(MIN_EFFORT_FRACTION, 1.0 - self.config.effort_loss_per_k * self.warmth_k)
        else:
            caps = self.max_force.copy()
        caps[self.hip_yaw_pitch_pair[1]] = 0.0
        return caps

    def compliance_rad(self) -> np.ndarray | float:
        """Sag per unit of rated effort: grows as the windings warm (stiffness falls), and is
        larger on softer roll servos."""
        compliance: np.ndarray | float = self.compliance_rad_at_max_effort
        if self.servo_model and self.config.stiffness_loss_per_k:
            compliance = compliance / np.maximum(0.2, 1.0 - self.config.stiffness_loss_per_k * self.warmth_k)
        if self.compliance_factor is not None:
            compliance = compliance * self.compliance_factor
        return compliance

    def update(self, torques_nm: np.ndarray) -> None:
        """One tick's load: sag towards its new value, windings warm or cool."""
        if self.compliance_rad_at_max_effort <= 0.0:
            return
        # Holding torque tau costs tau / Kp, Kp such that the full (episode-scaled) effort
        # costs the compliance.
        # (-tau) / F is -(tau / F) and |tau| / F is |tau / F| to the last bit: one division serves both.
        share = torques_nm / self.max_force
        target = -share * self.compliance_rad()
        if self._roll_play:
            target = target - self._half_roll_play_rad * np.tanh(torques_nm / self._roll_play_crossover_nm)
        # One motor drives both HipYawPitch joints: one sag for both (their mean, added as numpy's mean adds).
        left, right = self._hip_yaw_pitch
        target[left] = target[right] = (target[left] + (0.0 + target[right])) / 2.0
        self.sag_rad += SAG_FILTER * (target - self.sag_rad)
        if self._heating:
            load = np.minimum(1.0, np.abs(share))
            steady = self.config.heating_rise_at_max_effort_k * load * load
            self.warmth_k += self._heating_rate * (steady - self.warmth_k)


def _is_leg(name: str) -> bool:
    return any(part in name for part in ("Hip", "Knee", "Ankle"))
