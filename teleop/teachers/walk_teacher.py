"""A scripted walk teacher that plays the human with a Wiimote (thesis 4.3.1, 4.3.2, 4.3.3).

The teacher watches what a person chasing the robot sees -- the torso's tilt and sway, from
the simulator's ground truth (``GroundTruth.base_rpy_rad``, the centre of mass) -- and
answers with the four correction signals a Wiimote + Nunchuk would deliver:

- joint space: ``[C_roll_left, C_pitch_left, C_roll_right, C_pitch_right]`` in rad, after the
  thesis's gamma scaling (gamma = 0.1: a full 1 rad tilt of the controller is 0.1 rad);
- task space: ``[C_x_left, C_y_left, C_x_right, C_y_right]`` feet offsets in m (case (e)).

It is deliberately not a perfect controller, because a person is not:

- **reaction delay** (``reaction_delay_s``, 250 ms): it answers what it saw that long ago;
- **hand lag**: the hand follows the intended tilt through a first-order lag
  (``hand_time_constant_s``), so corrections are smooth, never steps;
- **tremor**: band-limited noise around ``tremor_hz`` (8 Hz, physiological tremor) of
  ``tremor_rad`` standard deviation on each controller axis;
- **saturation**: a wrist tilts at most ``saturation_tilt_rad`` (1 rad -> 0.1 rad after gamma);
- **attention lapses**: at random (``lapse_rate_hz``), for an exponentially distributed
  time (``lapse_mean_s``), it does not correct at all and releases the deadman;
- **deadman**: held only while intervening, i.e. after the seen tilt left the normal sway
  (``intervene_roll_rad`` / ``intervene_pitch_rad`` from the walk's normal lean) until it has
  been back inside the release band for ``min_intervention_s``.

The correction SIGNS were found by experiment on the simulated Nao (see
:data:`SIGN_NOTES`): with eqs. 4.1/4.2 a positive
``C_pitch`` (hip pitch +C, ankle pitch -C) pitches the walking torso *forward* (a constant
+0.05 rad moved the median torso pitch from -0.02 to +0.01..+0.03 rad), so a backward lean
(pitch < 0, the way the open-loop cycle falls) is answered with C_pitch > 0 (negative pitch
gain); the roll coupling that helps is positive (torso roll > 0 -> C_roll > 0 on both hips;
-0.5 made the robot fall within seconds on every seed, +0.5 walked farther than open loop).
In task space (measured the same way) a backward lean is answered with both feet forward
(negative x gain) and a roll > 0 with both feet towards +y (positive y gain).

The teacher is a pure object: :meth:`WalkTeacher.step` takes the time and what it sees and
returns a :class:`TeacherOutput`. The in-process runner (``tools.experiments.teaching_episode``)
feeds it from an episode observer; the live device (``teleop.devices.scripted.
walk_teacher_device``) feeds it from ground truth received over Zenoh.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from robot_side.common.validation import check_fields, load_section, one_of, ranged
from robot_side.link.vocabulary import CORRECTION_SPACES as TEACHER_SPACES, signal_names

SIGN_NOTES = (
    "joint space: C_roll = +roll_gain * torso roll (roll_gain > 0 helps, < 0 falls at once); "
    "C_pitch = pitch_gain * (torso pitch - normal lean), pitch_gain < 0 (a +C_pitch pitches the "
    "walking torso forward, the robot falls backward); task space: C_x = x_gain * pitch error "
    "with x_gain < 0 (leaning back -> both feet forward; +5 walked 1.65 m, -5 1.99 m, 6 seeds), "
    "C_y = y_gain * roll with y_gain > 0 (-5 walked 0.62 m)."
)


@dataclass(frozen=True)
class WalkTeacherConfig:
    """How the scripted walk teacher behaves.

    Attributes:
        space: ``"joint"`` (hip roll/pitch corrections, rad) or ``"task"`` (feet offsets, m).
        reaction_delay_s: the person's visual-motor delay; it reacts to what it saw this long ago.
        hand_time_constant_s: first-order lag of the hand following the intended tilt.
        roll_gain: controller tilt (rad) per rad of torso roll (joint space, before gamma).
        pitch_gain: controller tilt (rad) per rad of torso pitch error (joint space, before gamma).
        roll_rate_gain: controller tilt per rad/s of roll rate (anticipation of the sway).
        pitch_rate_gain: controller tilt per rad/s of pitch rate.
        task_pitch_gain: task space, controller tilt per rad of pitch error -> both feet along x.
        task_roll_gain: task space, controller tilt per rad of roll -> both feet along y.
        normal_pitch_rad: the walk's normal forward lean (the pitch error is measured from it).
        intervene_roll_rad: |roll| beyond this makes the teacher intervene.
        intervene_pitch_rad: |pitch - normal_pitch_rad| beyond this makes the teacher intervene.
        release_fraction: it stops once both errors are below this fraction of their thresholds...
        min_intervention_s: ...for this long (and it intervenes at least this long).
        gamma: the thesis's scale from controller tilt to joint correction (0.1).
        saturation_tilt_rad: the largest controller tilt a wrist gives (clamp, before gamma).
        task_scale_m_per_rad: task space, foot offset (m) per rad of controller tilt.
        tremor_rad: standard deviation of the tremor on each controller axis (rad).
        tremor_hz: centre frequency of the tremor band (physiological tremor, ~8 Hz).
        tremor_bandwidth_hz: width of the tremor band.
        lapse_rate_hz: how often (per second, Poisson) the person's attention lapses.
        lapse_mean_s: mean length of a lapse (exponential).
        start_delay_s: no corrections before this time (the walk starts).
        seed: the random stream of tremor and lapses.
    """

    space: str = one_of("joint", TEACHER_SPACES)
    # A person reacts to what the robot did a quarter of a second ago.
    reaction_delay_s: float = ranged(0.25, 0.0, None, "s")
    hand_time_constant_s: float = ranged(0.08, 0.0, None, "s")
    # Gains and thresholds tuned on training seeds 100-107 (40 s sessions, default uncertainty):
    # this teacher walked 2.80 m mean (joint) / 2.52 m (task) where no correction walked 1.68 m.
    roll_gain: float = ranged(5.0, None, None, "tilt per rad")
    pitch_gain: float = ranged(-2.0, None, None, "tilt per rad")
    roll_rate_gain: float = ranged(0.0, None, None, "tilt per rad/s")
    pitch_rate_gain: float = ranged(0.0, None, None, "tilt per rad/s")
    task_pitch_gain: float = ranged(-2.0, None, None, "tilt per rad")
    task_roll_gain: float = ranged(5.0, None, None, "tilt per rad")
    normal_pitch_rad: float = ranged(-0.03, None, None, "rad")
    intervene_roll_rad: float = ranged(0.03, 0.0, None, "rad", low_open=True)
    intervene_pitch_rad: float = ranged(0.08, 0.0, None, "rad", low_open=True)
    release_fraction: float = ranged(0.6, 0.0, 1.0, "fraction of the thresholds", low_open=True)
    min_intervention_s: float = ranged(0.3, 0.0, None, "s")
    gamma: float = ranged(0.1, 0.0, None, "rad of correction per rad of tilt", low_open=True)
    saturation_tilt_rad: float = ranged(1.0, 0.0, None, "rad", low_open=True)
    task_scale_m_per_rad: float = ranged(0.02, 0.0, None, "m per rad of tilt", low_open=True)
    tremor_rad: float = ranged(0.03, 0.0, None, "rad")
    tremor_hz: float = ranged(8.0, 0.0, None, "Hz", low_open=True)
    tremor_bandwidth_hz: float = ranged(3.0, 0.0, None, "Hz", low_open=True)
    lapse_rate_hz: float = ranged(0.05, 0.0, None, "per s")
    lapse_mean_s: float = ranged(1.5, 0.0, None, "s", low_open=True)
    start_delay_s: float = ranged(1.0, 0.0, None, "s")
    seed: int = 0

    def __post_init__(self) -> None:
        check_fields(self)

    @property
    def channels(self) -> tuple[str, ...]:
        return signal_names(self.space)

    @property
    def full_scale(self) -> float:
        """The largest correction magnitude: gamma (rad) or task_scale_m_per_rad (m) per rad of tilt."""
        scale = self.gamma if self.space == "joint" else self.task_scale_m_per_rad
        return scale * self.saturation_tilt_rad


def teacher_config_from_mapping(table: Mapping[str, Any], *, file: str = "<table>") -> WalkTeacherConfig:
    """Validate a mapping of config keys (a ``[walk_teacher]`` table); errors name the file and the key."""
    return load_section(WalkTeacherConfig, table, source=file, section="walk_teacher")


@dataclass(frozen=True)
class TiltObservation:
    """What the teacher sees at one instant (world frame, rad): the torso's roll and pitch.

    Attributes:
        t_s: when it was seen (seconds on the teacher's clock).
        roll_rad: torso roll (right-hand about the walking direction).
        pitch_rad: torso pitch (positive leaning forward).
        com_offset_m: optional (2,) horizontal offset of the centre of mass from the midpoint
            of the feet / torso; informative only (a person sees the sway, not the COM).
        fallen: the robot is on the ground (nothing to correct).
    """

    t_s: float
    roll_rad: float
    pitch_rad: float
    com_offset_m: tuple[float, float] | None = None
    fallen: bool = False


@dataclass(frozen=True)
class TeacherOutput:
    """The teacher's answer at one instant.

    Attributes:
        tilt_rad: (4,) the controller tilts (rad, saturated) in the channel order, before scaling.
        corrections: (4,) the corrections in the space's units (rad after gamma, or m).
        deadman: held (the teacher is intervening).
        lapsed: the teacher's attention lapsed at this instant.
    """

    tilt_rad: np.ndarray
    corrections: np.ndarray
    deadman: bool
    lapsed: bool


class _Tremor:
    """Band-limited noise: unit-variance AR(2) resonator at ``hz``, advanced per ``dt``."""

    def __init__(self, rng: np.random.Generator, hz: float, bandwidth_hz: float, n: int) -> None:
        self._rng = rng
        self._hz, self._bw = float(hz), float(bandwidth_hz)
        self._x1 = np.zeros(n)
        self._x2 = np.zeros(n)
        self._dt = None
        self._a1 = self._a2 = self._e_std = 0.0

    def _coefficients(self, dt: float) -> None:
        r = math.exp(-math.pi * self._bw * dt)
        w = 2 * math.pi * min(self._hz, 0.45 / dt) * dt
        self._a1, self._a2 = 2 * r * math.cos(w), -r * r
        a1, a2 = self._a1, self._a2
        # Stationary variance of x_t = a1 x_{t-1} + a2 x_{t-2} + e_t with var(e) = 1.
        var = (1 - a2) / ((1 + a2) * ((1 - a2) ** 2 - a1 * a1))
        self._e_std = 1.0 / math.sqrt(var)
        self._dt = dt

    def step(self, dt: float) -> np.ndarray:
        if self._dt is None or abs(dt - self._dt) > 1e-9:
            self._coefficients(dt)
        x = self._a1 * self._x1 + self._a2 * self._x2 + self._e_std * self._rng.standard_normal(self._x1.shape)
        self._x2, self._x1 = self._x1, x
        return x


class WalkTeacher:
    """The scripted walk teacher: ``step(t_s, seen)`` -> :class:`TeacherOutput`.

    Call ``step`` with non-decreasing ``t_s``; ``seen`` is the newest observation (or None if
    nothing new arrived; the teacher then keeps using what it has). The reaction delay picks,
    among the observations seen so far, the newest one at least ``reaction_delay_s`` old.
    """

    def __init__(self, config: WalkTeacherConfig | None = None) -> None:
        self.config = config or WalkTeacherConfig()
        c = self.config
        self._rng = np.random.default_rng([int(c.seed) & 0xFFFFFFFF, 7])
        self._tremor = _Tremor(self._rng, c.tremor_hz, c.tremor_bandwidth_hz, 4)
        self._seen: deque[TiltObservation] = deque(maxlen=4096)
        self._hand = np.zeros(4)
        self._last_t: float | None = None
        self._intervening = False
        self._since_s = 0.0  # when the current intervention started, or the calm began
        self._calm_since: float | None = None
        self._lapse_until = -1.0
        self._next_lapse = self._draw_next_lapse(0.0)
        self._prev_perceived: TiltObservation | None = None
        self.lapse_count = 0
        self.intervention_count = 0

    # -- internals ------------------------------------------------------------------------

    def _draw_next_lapse(self, t_s: float) -> float:
        rate = self.config.lapse_rate_hz
        return math.inf if rate <= 0 else t_s + float(self._rng.exponential(1.0 / rate))

    def perceived(self, t_s: float) -> TiltObservation | None:
        """The observation the teacher acts on at ``t_s``: the newest one seen ``reaction_delay_s`` ago."""
        cutoff = t_s - self.config.reaction_delay_s + 1e-9
        # Observations older than the one in use are never needed again.
        while len(self._seen) > 1 and self._seen[1].t_s <= cutoff:
            self._seen.popleft()
        if self._seen and self._seen[0].t_s <= cutoff:
            return self._seen[0]
        return None

    def errors(self, obs: TiltObservation) -> tuple[float, float]:
        """(roll error, pitch error) in rad: roll from upright, pitch from the normal lean."""
        return float(obs.roll_rad), float(obs.pitch_rad) - self.config.normal_pitch_rad

    def _intended_tilt(self, obs: TiltObservation, prev: TiltObservation | None) -> np.ndarray:
        c = self.config
        e_roll, e_pitch = self.errors(obs)
        roll_rate = pitch_rate = 0.0
        if prev is not None and obs.t_s > prev.t_s:
            dt = obs.t_s - prev.t_s
            roll_rate = (obs.roll_rad - prev.roll_rad) / dt
            pitch_rate = (obs.pitch_rad - prev.pitch_rad) / dt
        if c.space == "joint":
            roll = c.roll_gain * e_roll + c.roll_rate_gain * roll_rate
            pitch = c.pitch_gain * e_pitch + c.pitch_rate_gain * pitch_rate
            # Both hands the same way: Nunchuk (left) and Wiimote (right) tilt together.
            return np.array([roll, pitch, roll, pitch])
        # Task space [x_l, y_l, x_r, y_r]: the pitch hand moves the feet along x, the roll hand along y.
        x = c.task_pitch_gain * e_pitch + c.pitch_rate_gain * pitch_rate
        y = c.task_roll_gain * e_roll + c.roll_rate_gain * roll_rate
        return np.array([x, y, x, y])

    def _update_intervention(self, t_s: float, obs: TiltObservation) -> None:
        c = self.config
        e_roll, e_pitch = self.errors(obs)
        outside = abs(e_roll) > c.intervene_roll_rad or abs(e_pitch) > c.intervene_pitch_rad
        calm = (abs(e_roll) < c.release_fraction * c.intervene_roll_rad
                and abs(e_pitch) < c.release_fraction * c.intervene_pitch_rad)
        if not self._intervening:
            if outside:
                self._intervening = True
                self._since_s = t_s
                self._calm_since = None
                self.intervention_count += 1
            return
        if not calm:
            self._calm_since = None
            return
        if self._calm_since is None:
            self._calm_since = t_s
        if t_s - self._calm_since >= c.min_intervention_s and t_s - self._since_s >= c.min_intervention_s:
            self._intervening = False

    # -- public ---------------------------------------------------------------------------

    @property
    def intervening(self) -> bool:
        return self._intervening

    def step(self, t_s: float, seen: TiltObservation | None = None) -> TeacherOutput:
        c = self.config
        t_s = float(t_s)
        dt = 0.0 if self._last_t is None else max(0.0, t_s - self._last_t)
        self._last_t = t_s
        if seen is not None:
            if self._seen and seen.t_s < self._seen[-1].t_s:
                raise ValueError(f"observations must arrive in time order ({seen.t_s} < {self._seen[-1].t_s})")
            self._seen.append(seen)
        # Attention lapses: Poisson onsets, exponential lengths.
        if t_s >= self._next_lapse:
            self._lapse_until = t_s + float(self._rng.exponential(c.lapse_mean_s))
            self._next_lapse = self._draw_next_lapse(self._lapse_until)
            self.lapse_count += 1
        lapsed = t_s < self._lapse_until
        obs = self.perceived(t_s)
        active = obs is not None and not obs.fallen and t_s >= c.start_delay_s and not lapsed
        if active:
            self._update_intervention(t_s, obs)
        else:
            self._intervening = False
        target = np.zeros(4)
        if active and self._intervening:
            target = self._intended_tilt(obs, self._prev_perceived)
        if obs is not None:
            self._prev_perceived = obs
        # The hand follows the intention with a lag (smooth corrections, never a step) ...
        if dt > 0:
            a = 1.0 - math.exp(-dt / c.hand_time_constant_s) if c.hand_time_constant_s > 0 else 1.0
            self._hand += a * (target - self._hand)
        elif c.hand_time_constant_s == 0:
            self._hand = target.copy()
        # ... and trembles; the wrist saturates.
        tremor = c.tremor_rad * self._tremor.step(dt) if (dt > 0 and c.tremor_rad > 0) else np.zeros(4)
        tilt = np.clip(self._hand + tremor, -c.saturation_tilt_rad, c.saturation_tilt_rad)
        deadman = bool(active and self._intervening)
        if not deadman:
            # Deadman released: the robot applies nothing; the hand relaxes back to neutral.
            tilt = np.zeros(4)
        scale = c.gamma if c.space == "joint" else c.task_scale_m_per_rad
        return TeacherOutput(tilt_rad=tilt, corrections=scale * tilt, deadman=deadman, lapsed=lapsed)


def observation_from_truth(t_s: float, truth: Any) -> TiltObservation:
    """A :class:`TiltObservation` from a ``robot_side.endpoints.protocol.GroundTruth``-like object."""
    rpy = np.asarray(truth.base_rpy_rad, dtype=float)
    com = np.asarray(truth.com_position_m, dtype=float)
    base = np.asarray(truth.base_position_m, dtype=float)
    return TiltObservation(t_s=float(t_s), roll_rad=float(rpy[0]), pitch_rad=float(rpy[1]),
                           com_offset_m=(float(com[0] - base[0]), float(com[1] - base[1])),
                           fallen=bool(truth.fallen))
