"""The simulated Nao's uncertainty model (thesis 4.1: sensing, actuation, environment).

Every magnitude is a field of :class:`UncertaintyConfig`; a level is a named instance.
``"none"`` turns everything off, so a run is bit-identical whatever the seed.

* ``"servo"`` (:data:`SERVO_UNCERTAINTY`, also ``"default"``): the thesis's failure mode
  (4.1, figs. 4.2 and 4.6). The stance leg cannot hold its trajectory under the body's weight,
  and it gets worse as the servos warm up, so the open-loop walk drifts into a sway it cannot
  hold over several steps. Its sources are drawn at three scopes: *per robot* (from the robot
  seed, the same in every episode of one physical robot: actuation calibration offsets, a
  torso centre-of-mass error, left/right servo strength), *per episode* (from the episode seed:
  how warm the robot starts, the battery, the carpet's give, friction, the clunk of the roll
  joints' gear play when the load changes sides) and *within an episode* (winding temperature
  following the squared load; stiffness and effort cap falling with it).
* ``"stance_sag"`` (:data:`STANCE_SAG_UNCERTAINTY`): the servo world re-calibrated so that the
  stance leg's sag, not the pitch chain, ends the walk: the servos warm more under load (the hip
  rolls, which hold the body sideways in single support, are the most loaded and soften first),
  they start cooler, the thermal current limit is off (in ``servo`` it made the knees give way
  and every fall went backwards), and the carpet is softer and less damped.
  The sideways sway grows over several steps before most falls; see the level's comment for
  what its calibration checks show (not all pass).
* ``"pushes"`` (:data:`PUSH_UNCERTAINTY`): the previous world, in which every open-loop fall
  came from a random push; kept as a robustness condition and reproducing the numbers the
  previous ``"default"`` gave.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from robot_side.common.validation import ConfigError, check_fields, ranged


@dataclass(frozen=True)
class UncertaintyConfig:
    """Magnitudes of every source of uncertainty; all zero means a deterministic world.

    Attributes:
        accelerometer_noise_std_mps2: white noise on each accelerometer axis per frame.
        gyroscope_noise_std_radps: white noise on each gyroscope axis per frame.
        torso_angle_noise_std_rad: white noise on AngleX/AngleY per frame.
        joint_sensing_offset_std_rad: per-episode constant error of each joint's position
            sensor (calibration error), drawn once per episode.
        joint_sensing_noise_std_rad: white noise on each measured joint position.
        joint_backlash_rad: gear play: the joint's target follows the command only once
            the command has moved this far back the other way (a dead band).
        motor_strength_std: per-episode multiplicative factor on each joint's effort
            limit, drawn from N(1, std) and clipped to [0.5, 1.5].
        floor_friction_mean: the floor's lateral friction coefficient.
        floor_friction_std: per-episode spread of that coefficient (clipped to >= 0.3).
        carpet_amplitude_m: peak height of the mildly uneven carpet (0: a flat plane).
        carpet_wavelength_m: spatial scale of the carpet's bumps.
        floor_slope_max_rad: per-episode inclination of the whole floor: a gentle slope of
            uniform size in [0, max] that falls away in a uniformly random direction (a hall
            floor is never quite level; the cycle was not tuned for this one's slope). Off in
            the default level: on the shipped cycle slopes of 3-5 degrees fall at once and
            gentler ones never do (session notes), so it is a robustness test, not the
            calibrated world.
        push_mean_interval_s: mean time between random pushes on the torso (0: no pushes);
            intervals are exponential.
        push_impulse_ns: size of one push, N*s, horizontal, random direction.

        robot_seed: which physical robot this is: seeds every per-robot draw below (an
            integer; the same robot seed gives the same robot in every episode).
        actuation_offset_std_rad: per robot, the calibration error of the hip and ankle roll
            and pitch servos: the servo holds ``command + offset`` while its own encoder (the
            joint sensor) reads as if it held the command. Drawn N(0, std) per joint.
        torso_com_shift_std_m: per robot, a mass-distribution error: the torso's centre of
            mass moved by N(0, std) along x and y (cabling, a replaced battery, the payload).
        side_strength_std: per robot, one multiplicative factor on the effort cap of every
            leg servo of the left side and one for the right, N(1, std) clipped to [0.5, 1.5]
            (two leg chains from different batches).
        initial_warmth_max_k: per episode, how warm the robot starts from earlier runs: each
            leg servo's winding starts U(0, max) kelvin above ambient (one draw per episode,
            shared by the joints).
        battery_factor_min: per episode, the battery's state of charge as a factor on every
            servo's effort cap, U(min, 1) (1: no effect).
        carpet_stiffness_min_npm: per episode, the floor contact's stiffness (carpet sink),
            log-uniform in [min, max] N/m, with ``carpet_damping_ratio`` of critical damping for
            a 5 kg robot; 0 leaves PyBullet's rigid contact (as before).
        carpet_stiffness_max_npm: upper end of that draw.
        carpet_damping_ratio: the carpet's damping as a fraction of critical.
        roll_backlash_rad: the gear play of the hip and ankle roll joints felt when the load
            changes sides (the clunk as the weight passes from one foot to the other, not only
            when the command reverses): the output sits half the play on the side the load
            pushes it to. Per episode its size is drawn U(0.5, 1.5) times this value.
        heating_time_constant_s: within an episode, the time constant of each servo's winding
            temperature following its load (tens of seconds).
        heating_rise_at_max_effort_k: the steady temperature rise of a servo that holds its
            full rated effort continuously; the rise follows the squared load (I^2 R).
        stiffness_loss_per_k: fraction of a servo's stiffness lost per kelvin of warmth (a
            warm motor's constant falls): compliance grows as 1 / (1 - loss * warmth).
        effort_loss_per_k: fraction of a servo's effort cap lost per kelvin (the firmware's
            thermal current limit).
        roll_compliance_factor: per robot, the hip and ankle roll servos' compliance (sag per
            unit of rated effort) as a multiple of the other servos' (worn roll gearboxes, a
            softer servo batch); 1: as rated. Added after ``fig417_servo.toml``; at 1 the
            servo model is the one registered there, operation for operation.
    """

    accelerometer_noise_std_mps2: float = ranged(0.0, 0.0, None, "m/s^2")
    gyroscope_noise_std_radps: float = ranged(0.0, 0.0, None, "rad/s")
    torso_angle_noise_std_rad: float = ranged(0.0, 0.0, None, "rad")
    joint_sensing_offset_std_rad: float = ranged(0.0, 0.0, None, "rad")
    joint_sensing_noise_std_rad: float = ranged(0.0, 0.0, None, "rad")
    joint_backlash_rad: float = ranged(0.0, 0.0, None, "rad")
    motor_strength_std: float = ranged(0.0, 0.0, None, "fraction")
    floor_friction_mean: float = ranged(0.9, 0.0, None, "friction coefficient")
    floor_friction_std: float = ranged(0.0, 0.0, None, "friction coefficient")
    carpet_amplitude_m: float = ranged(0.0, 0.0, None, "m")
    carpet_wavelength_m: float = ranged(0.3, 0.0, None, "m, > 0", low_open=True)
    floor_slope_max_rad: float = ranged(0.0, 0.0, None, "rad")
    push_mean_interval_s: float = ranged(0.0, 0.0, None, "s; 0: no pushes")
    push_impulse_ns: float = ranged(0.0, 0.0, None, "N s")
    robot_seed: int = ranged(0, 0, None, "robot seed")
    actuation_offset_std_rad: float = ranged(0.0, 0.0, None, "rad")
    torso_com_shift_std_m: float = ranged(0.0, 0.0, None, "m")
    side_strength_std: float = ranged(0.0, 0.0, None, "fraction")
    initial_warmth_max_k: float = ranged(0.0, 0.0, None, "K")
    battery_factor_min: float = ranged(1.0, 0.3, 1.0, "factor on effort")
    carpet_stiffness_min_npm: float = ranged(0.0, 0.0, None, "N/m; 0: rigid")
    carpet_stiffness_max_npm: float = ranged(0.0, 0.0, None, "N/m; 0: rigid")
    carpet_damping_ratio: float = ranged(1.0, 0.0, None, "fraction of critical")
    roll_backlash_rad: float = ranged(0.0, 0.0, None, "rad")
    heating_time_constant_s: float = ranged(30.0, 1.0, None, "s")
    heating_rise_at_max_effort_k: float = ranged(0.0, 0.0, None, "K")
    stiffness_loss_per_k: float = ranged(0.0, 0.0, 0.02, "1/K")
    effort_loss_per_k: float = ranged(0.0, 0.0, 0.02, "1/K")
    roll_compliance_factor: float = ranged(1.0, 0.0, 20.0, "x rated compliance", low_open=True)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.carpet_stiffness_max_npm < self.carpet_stiffness_min_npm:
            raise ConfigError("UncertaintyConfig: carpet_stiffness_max_npm must be >= carpet_stiffness_min_npm")
        if self.carpet_stiffness_max_npm > 0.0 and self.carpet_stiffness_min_npm <= 0.0:
            raise ConfigError("UncertaintyConfig: carpet_stiffness_min_npm must be > 0 when a carpet stiffness is drawn")
        if int(self.robot_seed) != self.robot_seed:
            raise ConfigError(f"UncertaintyConfig: robot_seed = {self.robot_seed!r}: must be an integer")

    @property
    def is_deterministic(self) -> bool:
        """True when no source of randomness is on (the seed then changes nothing)."""
        return self == replace(UncertaintyConfig(), floor_friction_mean=self.floor_friction_mean,
                               carpet_wavelength_m=self.carpet_wavelength_m, robot_seed=self.robot_seed,
                               carpet_damping_ratio=self.carpet_damping_ratio,
                               heating_time_constant_s=self.heating_time_constant_s)

    @property
    def has_servo_model(self) -> bool:
        """True when any per-robot or servo-heating source is on (the ``servo`` world)."""
        base = replace(UncertaintyConfig(), robot_seed=self.robot_seed,
                       heating_time_constant_s=self.heating_time_constant_s)
        return any(getattr(self, f) != getattr(base, f) for f in SERVO_FIELDS)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


# The fields of the servo world (everything after the push world's sources).
SERVO_FIELDS: tuple[str, ...] = (
    "actuation_offset_std_rad", "torso_com_shift_std_m", "side_strength_std", "initial_warmth_max_k",
    "battery_factor_min", "carpet_stiffness_min_npm", "carpet_stiffness_max_npm", "carpet_damping_ratio",
    "roll_backlash_rad", "heating_rise_at_max_effort_k", "stiffness_loss_per_k", "effort_loss_per_k",
    "roll_compliance_factor",
)

# Fields added after a pre-registration file was written, with the value that reproduces the
# world registered before them exactly: such a file may leave them out.
LATER_FIELDS_NEUTRAL: dict[str, float] = {"roll_compliance_factor": 1.0}

NO_UNCERTAINTY = UncertaintyConfig()

# The "pushes" level (the previous "default"): the only place these numbers are written. They are chosen, not
# measured on a robot: sensor noise about one count of the V2 accelerometer scale
# (0.15 m/s^2), encoder errors of a fraction of a degree, a 10 % spread of motor strength,
# a few millimetres of carpet and an occasional mild push, to be calibrated so that the
# open-loop walk cycle falls after metres, as the thesis's did (203 cm mean, 327 cm max).
PUSH_UNCERTAINTY = UncertaintyConfig(
    accelerometer_noise_std_mps2=0.15,
    gyroscope_noise_std_radps=0.02,
    torso_angle_noise_std_rad=0.005,
    joint_sensing_offset_std_rad=0.005,
    joint_sensing_noise_std_rad=0.002,
    joint_backlash_rad=0.01,
    motor_strength_std=0.1,
    floor_friction_mean=0.9,
    floor_friction_std=0.1,
    carpet_amplitude_m=0.003,
    carpet_wavelength_m=0.3,
    push_mean_interval_s=4.0,
    push_impulse_ns=1.4,
)

# The "servo" level: the push world's sensing noise, encoder errors, friction and carpet
# bumps, no pushes, and the servo sources. Magnitudes calibrated against the open-loop walk
# (case a) only, then frozen (session note i12: six probe rounds of 6-9 walks each; larger
# per-robot offsets, 0.01 rad, put some robots into a rocking sway that walks backwards without
# falling; weaker heating never fell in 60 s). The hip roll, the most loaded servo, warms by
# about 200 K x 0.33 (its mean squared load) at steady state; stiffness 1.5 %/K. The
# pre-registration file (tools/experiments/preregistration/fig417_servo.toml) repeats every number;
# ``mrmc experiment world`` prints the calibration checks.
SERVO_UNCERTAINTY = replace(
    PUSH_UNCERTAINTY,
    push_mean_interval_s=0.0,
    push_impulse_ns=0.0,
    actuation_offset_std_rad=0.004,
    torso_com_shift_std_m=0.002,
    side_strength_std=0.03,
    initial_warmth_max_k=35.0,
    battery_factor_min=0.85,
    carpet_stiffness_min_npm=3.0e4,
    carpet_stiffness_max_npm=1.0e5,
    carpet_damping_ratio=1.0,
    roll_backlash_rad=0.01,
    heating_time_constant_s=20.0,
    heating_rise_at_max_effort_k=200.0,
    stiffness_loss_per_k=0.015,
    effort_loss_per_k=0.004,
)
DEFAULT_UNCERTAINTY = SERVO_UNCERTAINTY

# The "stance_sag" level: the servo world with the magnitudes changed below, calibrated against the
# open loop (case a) only, then frozen (session note i12b: 13 rounds of 16 walks). Measured there:
# in ``servo`` every open-loop fall is backwards (the knees' thermal current limit and sag lean the
# robot back while the sideways sway stays flat), and a softer hip roll alone on a rigid floor
# locks into a large, stable rocking that walks backwards. Here the stiffness falls 1.5 %/K (as in
# servo) of a steady rise of up to 250 K x (load / rated)^2 (the hip roll, mean squared load ~0.25,
# softens first), with no thermal current limit, and a carpet of 6-12 kN/m per contact point (about
# 1 mm of sink standing, 0.4 of critical damping) on which the growing sway ends in a fall. Its checks (``mrmc experiment
# world --uncertainty stance_sag --band warm-matched``): on robot 1 the distance figures and the
# gate's lead pass (robots 2 and 3: mean 0.99 m, one backward walker each); the roll amplitude grows over the last 3 cycles before only ~15 % of falls, the AccX/AccY
# z growth before ~50 %, and the gate is open on 7-8 % of the first 10 s. Every fall still ends
# backwards (16 of 16, robot 1): the sway grows to 0.2-0.46 rad before about half of them, then the
# robot rocks 2-4 cycles and tips back; the rest tip back with no sway. So it is a named level, not
# the default, and has no pre-registration.
STANCE_SAG_UNCERTAINTY = replace(
    SERVO_UNCERTAINTY,
    actuation_offset_std_rad=0.002,
    initial_warmth_max_k=15.0,
    carpet_stiffness_min_npm=6.0e3,
    carpet_stiffness_max_npm=1.2e4,
    carpet_damping_ratio=0.4,
    heating_rise_at_max_effort_k=250.0,
    stiffness_loss_per_k=0.015,
    effort_loss_per_k=0.0,
)

UNCERTAINTY_LEVELS: dict[str, UncertaintyConfig] = {
    "none": NO_UNCERTAINTY,
    "default": DEFAULT_UNCERTAINTY,
    "servo": SERVO_UNCERTAINTY,
    "pushes": PUSH_UNCERTAINTY,
    "stance_sag": STANCE_SAG_UNCERTAINTY,
}
UNCERTAINTY_LEVEL_NAMES: tuple[str, ...] = tuple(UNCERTAINTY_LEVELS)


def resolve_uncertainty(value: str | UncertaintyConfig | dict[str, Any]) -> UncertaintyConfig:
    """A level name, a config, or a TOML table (``{"level": "servo", "robot_seed": 2}``)."""
    if isinstance(value, UncertaintyConfig):
        return value
    if isinstance(value, str):
        if value not in UNCERTAINTY_LEVELS:
            raise ValueError(f"unknown uncertainty level {value!r}; known: {', '.join(UNCERTAINTY_LEVELS)}")
        return UNCERTAINTY_LEVELS[value]
    if isinstance(value, dict):
        table = dict(value)
        base = resolve_uncertainty(table.pop("level", "none"))
        known = {f.name for f in fields(UncertaintyConfig)}
        unknown = sorted(set(table) - known)
        if unknown:
            raise ValueError(f"unknown uncertainty keys {unknown}; known: {sorted(known)}")
        return replace(base, **{k: (int(v) if k == "robot_seed" else float(v)) for k, v in table.items()})
    raise TypeError(f"uncertainty must be a level name, UncertaintyConfig or table, not {type(value).__name__}")


@dataclass(frozen=True)
class EpisodeDraw:
    """What one episode's seed decided once, at its start."""

    joint_sensing_offset_rad: np.ndarray
    motor_strength: np.ndarray
    floor_friction: float
    carpet_seed: int
    floor_slope_rp_rad: tuple[float, float] = (0.0, 0.0)


def draw_episode(config: UncertaintyConfig, rng: np.random.Generator, n_joints: int) -> EpisodeDraw:
    """Draw the per-episode constants; with zero magnitudes nothing random is used."""
    offset = rng.normal(0.0, config.joint_sensing_offset_std_rad, n_joints) if config.joint_sensing_offset_std_rad else np.zeros(n_joints)
    strength = (np.clip(rng.normal(1.0, config.motor_strength_std, n_joints), 0.5, 1.5)
                if config.motor_strength_std else np.ones(n_joints))
    friction = (max(0.3, float(rng.normal(config.floor_friction_mean, config.floor_friction_std)))
                if config.floor_friction_std else config.floor_friction_mean)
    carpet_seed = int(rng.integers(0, 2**31 - 1))
    # Drawn last, so that turning the slope on leaves every other per-episode draw as it was.
    slope = (0.0, 0.0)
    if config.floor_slope_max_rad:
        size, towards = rng.uniform(0.0, config.floor_slope_max_rad), rng.uniform(0.0, 2.0 * np.pi)
        slope = (float(size * np.sin(towards)), float(size * np.cos(towards)))
    return EpisodeDraw(offset, strength, friction, carpet_seed, slope)


@dataclass(frozen=True)
class RobotDraw:
    """What one robot seed decided: the constants of one physical robot."""

    actuation_offset_rad: np.ndarray  # per body joint; non-zero on hip/ankle roll and pitch only
    torso_com_shift_m: tuple[float, float]
    side_strength: tuple[float, float]  # (left, right) factors on the leg servos' effort caps


# The joints whose calibration error the servo world draws (thesis 4.1: the stance leg).
CALIBRATED_JOINTS: tuple[str, ...] = (
    "LHipRoll", "LHipPitch", "LAnkleRoll", "LAnklePitch", "RHipRoll", "RHipPitch", "RAnkleRoll", "RAnklePitch",
)


def draw_robot(config: UncertaintyConfig, joint_names: tuple[str, ...]) -> RobotDraw:
    """The per-robot constants from ``config.robot_seed``; zero magnitudes draw nothing."""
    rng = np.random.default_rng([int(config.robot_seed), 5])
    offset = np.zeros(len(joint_names))
    if config.actuation_offset_std_rad:
        for name in CALIBRATED_JOINTS:
            offset[joint_names.index(name)] = rng.normal(0.0, config.actuation_offset_std_rad)
    shift = ((float(rng.normal(0.0, config.torso_com_shift_std_m)), float(rng.normal(0.0, config.torso_com_shift_std_m)))
             if config.torso_com_shift_std_m else (0.0, 0.0))
    sides = (tuple(float(v) for v in np.clip(rng.normal(1.0, config.side_strength_std, 2), 0.5, 1.5))
             if config.side_strength_std else (1.0, 1.0))
    return RobotDraw(offset, shift, sides)


@dataclass(frozen=True)
class ServoEpisodeDraw:
    """What one episode's seed decided for the servo sources (a stream of its own, so that the
    push world's draws stay what they were)."""

    initial_warmth_k: float
    battery_factor: float
    carpet_stiffness_npm: float  # 0: rigid contact
    roll_backlash_rad: float


def draw_servo_episode(config: UncertaintyConfig, rng: np.random.Generator) -> ServoEpisodeDraw:
    warmth = float(rng.uniform(0.0, config.initial_warmth_max_k)) if config.initial_warmth_max_k else 0.0
    battery = float(rng.uniform(config.battery_factor_min, 1.0)) if config.battery_factor_min < 1.0 else 1.0
    stiffness = 0.0
    if config.carpet_stiffness_max_npm > 0.0:
        low, high = np.log(config.carpet_stiffness_min_npm), np.log(config.carpet_stiffness_max_npm)
        stiffness = float(np.exp(rng.uniform(low, high)))
    backlash = float(config.roll_backlash_rad * rng.uniform(0.5, 1.5)) if config.roll_backlash_rad else 0.0
    return ServoEpisodeDraw(warmth, battery, stiffness, backlash)
