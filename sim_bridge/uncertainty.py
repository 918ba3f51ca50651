"""The simulated Nao's uncertainty model (thesis 4.1: sensing, actuation, environment).

Every magnitude is a field of :class:`UncertaintyConfig`; a level is a named instance.
``"none"`` turns everything off, so a run is bit-identical whatever the seed. ``"default"``
is :data:`DEFAULT_UNCERTAINTY`, the one place its numbers live (to be calibrated so that the
open-loop walk cycle falls after a few metres, as the thesis's real one did).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np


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
    """

    accelerometer_noise_std_mps2: float = 0.0
    gyroscope_noise_std_radps: float = 0.0
    torso_angle_noise_std_rad: float = 0.0
    joint_sensing_offset_std_rad: float = 0.0
    joint_sensing_noise_std_rad: float = 0.0
    joint_backlash_rad: float = 0.0
    motor_strength_std: float = 0.0
    floor_friction_mean: float = 0.9
    floor_friction_std: float = 0.0
    carpet_amplitude_m: float = 0.0
    carpet_wavelength_m: float = 0.3
    floor_slope_max_rad: float = 0.0
    push_mean_interval_s: float = 0.0
    push_impulse_ns: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not np.isfinite(value) or value < 0.0:
                raise ValueError(f"uncertainty {f.name} = {value!r}: must be finite and >= 0")
        if self.carpet_wavelength_m <= 0.0:
            raise ValueError(f"uncertainty carpet_wavelength_m = {self.carpet_wavelength_m}: must be > 0")

    @property
    def is_deterministic(self) -> bool:
        """True when no source of randomness is on (the seed then changes nothing)."""
        return self == replace(UncertaintyConfig(), floor_friction_mean=self.floor_friction_mean,
                               carpet_wavelength_m=self.carpet_wavelength_m)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


NO_UNCERTAINTY = UncertaintyConfig()

# The "default" level: the only place these numbers are written. They are chosen, not
# measured on a robot: sensor noise about one count of the V2 accelerometer scale
# (0.15 m/s^2), encoder errors of a fraction of a degree, a 10 % spread of motor strength,
# a few millimetres of carpet and an occasional mild push, to be calibrated so that the
# open-loop walk cycle falls after metres, as the thesis's did (203 cm mean, 327 cm max).
DEFAULT_UNCERTAINTY = UncertaintyConfig(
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

UNCERTAINTY_LEVELS: dict[str, UncertaintyConfig] = {
    "none": NO_UNCERTAINTY,
    "default": DEFAULT_UNCERTAINTY,
}


def resolve_uncertainty(value: str | UncertaintyConfig | dict[str, Any]) -> UncertaintyConfig:
    """A level name, a config, or a TOML table (``{"level": "default", "push_impulse_ns": 0}``)."""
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
        return replace(base, **{k: float(v) for k, v in table.items()})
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
