"""The walk's correction policies (thesis 4.4), built from the domain-independent generalisers.

The walk names its state components; :func:`walk_state` / :func:`walk_state_matrix` build
them from the walk phase t and the smoothed sensor vector (``MODEL_SENSOR_NAMES`` order), so
fitting (from logs) and the controller (per tick) compute exactly the same state:

- ``"phase"``: the walk phase t in 0..T-1;
- any of ``MODEL_SENSOR_NAMES`` (``"AngleX"``, ``"AccelerometerY"``, ...): the smoothed value
  in NAOqi units;
- ``"AccelerometerX_counts"`` / ``"..Y_counts"`` / ``"..Z_counts"``: the smoothed accelerometer
  on the Nao V2 integer scale of the thesis, -128..127 for -2 g..2 g
  (:func:`robot_side.endpoints.protocol.v2_accelerometer_counts`).

The three policies of figure 4.17:

- (b) :func:`hand_tuned_linear`: C = A X + B, torso AngleX -> hip roll L/R, AngleY -> hip
  pitch L/R, joint space;
- (c) :func:`fit_normal_fit`: normal fits per accelerometer value, 256 bins, AccX -> roll
  L/R, AccY -> pitch L/R (fig. 4.14), joint space;
- (e) :func:`fit_lwr`: LWR per walk phase, state <t, AccX, AccY>, task-space feet offsets
  [C_x_left, C_y_left, C_x_right, C_y_right] (m).

A policy's space follows from its ``action_names`` (:func:`policy_space`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from robot_side.endpoints.protocol import v2_accelerometer_counts
from robot_side.mc.correction import CorrectionPolicy
from robot_side.mc.generalisers import (
    LinearCoupling,
    LocallyWeightedRegression,
    NormalFitPerBin,
)
from robot_side.walk.cycle import MODEL_SENSOR_NAMES
from robot_side.walk.joint_space import SIGNAL_NAMES
from robot_side.walk.task_space import TASK_SIGNAL_NAMES

PHASE = "phase"
_ACC = ("AccelerometerX", "AccelerometerY", "AccelerometerZ")
COUNT_NAMES: tuple[str, ...] = tuple(f"{a}_counts" for a in _ACC)
STATE_FEATURES: tuple[str, ...] = (PHASE, *MODEL_SENSOR_NAMES, *COUNT_NAMES)

NF_STATE: tuple[str, ...] = ("AccelerometerX_counts", "AccelerometerY_counts")
LWR_STATE: tuple[str, ...] = (PHASE, "AccelerometerX_counts", "AccelerometerY_counts")
LINEAR_STATE: tuple[str, ...] = ("AngleX", "AngleY")

# Hand-tuned coupling (case b), tuned as the thesis did: by watching the robot walk (here the
# simulated Nao, 6 seeds, 40 s cap, continuous application so the sign shows). +C on both hip
# rolls with -C on the ankle rolls (eq. 4.1) acts mostly as an ankle-roll torque against the
# tilt when the torso rolls with AngleX > 0, so the roll gain is positive: -0.5 made the robot
# fall within a second on every seed, +0.5 walked farther than open loop (1.98 vs 1.29 m
# mean). The pitch coupling mattered much less (+0.5: 1.53 m, 0: 1.98 m, -0.5: 1.79 m with
# roll +0.5); a small negative gain keeps the hips over the feet when leaning forward.
# Size: 0.2 rad of tilt (falling) -> a 0.1 rad hip correction, the full scale of the thesis's
# teacher (gamma = 0.1 times a Wiimote's ~1 rad); the limit caps a fall's larger tilts there too.
DEFAULT_ROLL_GAIN = 0.5
DEFAULT_PITCH_GAIN = -0.25
DEFAULT_LIMIT_RAD = 0.1


def policy_space(policy: CorrectionPolicy) -> str:
    """``"joint"`` or ``"task"``: which mapping a walk policy's corrections need."""
    names = tuple(policy.action_names)
    if names == SIGNAL_NAMES:
        return "joint"
    if names == TASK_SIGNAL_NAMES:
        return "task"
    raise ValueError(f"policy actions {names} are neither joint-space {SIGNAL_NAMES} nor task-space {TASK_SIGNAL_NAMES}")


def _check_names(state_names: Sequence[str]) -> None:
    unknown = [n for n in state_names if n not in STATE_FEATURES]
    if unknown:
        raise ValueError(f"unknown walk state components {unknown}; known: {STATE_FEATURES}")


def walk_state_matrix(state_names: Sequence[str], phases: np.ndarray, smoothed: np.ndarray) -> np.ndarray:
    """(N, D) states for ``state_names`` from phases (N,) and smoothed sensors (N, 7)."""
    _check_names(state_names)
    s = np.asarray(smoothed, dtype=float)
    if s.ndim != 2 or s.shape[1] != len(MODEL_SENSOR_NAMES):
        raise ValueError(f"smoothed sensors must be (N, {len(MODEL_SENSOR_NAMES)}), got {s.shape}")
    ph = np.asarray(phases, dtype=float).reshape(-1)
    if ph.shape[0] != s.shape[0]:
        raise ValueError(f"phases ({ph.shape[0]}) and sensors ({s.shape[0]}) differ in length")
    counts = v2_accelerometer_counts(s[:, :3]).astype(float)
    cols = []
    for name in state_names:
        if name == PHASE:
            cols.append(ph)
        elif name in COUNT_NAMES:
            cols.append(counts[:, COUNT_NAMES.index(name)])
        else:
            cols.append(s[:, MODEL_SENSOR_NAMES.index(name)])
    return np.column_stack(cols) if cols else np.zeros((s.shape[0], 0))


class WalkStateBuilder:
    """Builds one policy state per tick from (phase, smoothed sensors), without per-name lookups."""

    def __init__(self, state_names: Sequence[str]) -> None:
        _check_names(state_names)
        self.state_names = tuple(state_names)
        self._plan = []
        for name in self.state_names:
            if name == PHASE:
                self._plan.append(("phase", 0))
            elif name in COUNT_NAMES:
                self._plan.append(("counts", COUNT_NAMES.index(name)))
            else:
                self._plan.append(("sensor", MODEL_SENSOR_NAMES.index(name)))
        self._needs_counts = any(kind == "counts" for kind, _ in self._plan)

    def __call__(self, phase: int, smoothed: np.ndarray) -> np.ndarray:
        s = np.asarray(smoothed, dtype=float)
        counts = v2_accelerometer_counts(s[:3]) if self._needs_counts else None
        out = np.empty(len(self._plan))
        for i, (kind, j) in enumerate(self._plan):
            out[i] = phase if kind == "phase" else (counts[j] if kind == "counts" else s[j])
        return out


def walk_state(state_names: Sequence[str], phase: int, smoothed: np.ndarray) -> np.ndarray:
    """One state vector for ``state_names`` (see the module docstring)."""
    return WalkStateBuilder(state_names)(phase, smoothed)


def hand_tuned_linear(*, roll_gain: float = DEFAULT_ROLL_GAIN, pitch_gain: float = DEFAULT_PITCH_GAIN,
                      roll_offset_rad: Sequence[float] = (0.0, 0.0), pitch_offset_rad: Sequence[float] = (0.0, 0.0),
                      limit_rad: float | None = DEFAULT_LIMIT_RAD) -> LinearCoupling:
    """Case (b): C_roll_{L,R} = roll_gain AngleX + B, C_pitch_{L,R} = pitch_gain AngleY + B."""
    gain = np.array([[roll_gain, 0.0], [0.0, pitch_gain], [roll_gain, 0.0], [0.0, pitch_gain]])
    offset = np.array([roll_offset_rad[0], pitch_offset_rad[0], roll_offset_rad[1], pitch_offset_rad[1]], dtype=float)
    return LinearCoupling(state_names=LINEAR_STATE, action_names=SIGNAL_NAMES, gain=gain, offset=offset,
                          limit_abs=limit_rad)


def fit_normal_fit(acc_counts: np.ndarray, corrections_rad: np.ndarray, *, min_points: int = 3,
                   empty: str = "nearest") -> NormalFitPerBin:
    """Case (c): 256 bins over AccX/AccY counts; AccX -> roll L/R, AccY -> pitch L/R.

    Args:
        acc_counts: (N, 2) smoothed AccX, AccY on the V2 integer scale (``NF_STATE``).
        corrections_rad: (N, 4) joint-space corrections in ``SIGNAL_NAMES`` order.
    """
    return NormalFitPerBin.fit(acc_counts, corrections_rad, state_names=NF_STATE, action_names=SIGNAL_NAMES,
                               input_for_output=(0, 1, 0, 1), bin_low=-128, bin_high=127,
                               min_points=min_points, empty=empty)


def fit_lwr(phases: np.ndarray, acc_counts: np.ndarray, corrections_m: np.ndarray, *, cycle_length: int,
            bandwidth: float = 1.0, max_distance: float = float("inf")) -> LocallyWeightedRegression:
    """Case (e): LWR per walk phase over <AccX, AccY> counts; task-space feet offsets.

    Args:
        phases: (N,) walk phase of each demonstration, 0..cycle_length-1.
        acc_counts: (N, 2) smoothed AccX, AccY counts.
        corrections_m: (N, 4) task-space corrections in ``TASK_SIGNAL_NAMES`` order (m).
        cycle_length: T, the number of phases (the partition's keys).
    """
    states = np.column_stack([np.asarray(phases, dtype=float).reshape(-1), np.asarray(acc_counts, dtype=float)])
    return LocallyWeightedRegression.fit(states, corrections_m, state_names=LWR_STATE, action_names=TASK_SIGNAL_NAMES,
                                         key_column=0, n_keys=int(cycle_length), bandwidth=bandwidth,
                                         max_distance=max_distance)


FIT_METHODS: tuple[str, ...] = ("linear", "nf", "lwr")


def fit_walk_policy(method: str, *, phases: np.ndarray, smoothed: np.ndarray, corrections: np.ndarray | None,
                    cycle_length: int) -> CorrectionPolicy:
    """The policy of ``mrmc fit --method {linear,nf,lwr}`` from per-tick log arrays.

    Args:
        method: ``"linear"`` (hand-tuned; ignores the data), ``"nf"`` or ``"lwr"``.
        phases: (N,) walk phase of each selected demonstration.
        smoothed: (N, 7) smoothed sensors, ``MODEL_SENSOR_NAMES`` order.
        corrections: (N, 4) the teacher's corrections: joint-space (rad) for ``nf``,
            task-space (m) for ``lwr``.
        cycle_length: T of the walk cycle the session ran.
    """
    if method == "linear":
        return hand_tuned_linear()
    if corrections is None:
        raise ValueError(f"method {method!r} needs corrections")
    if method == "nf":
        return fit_normal_fit(walk_state_matrix(NF_STATE, phases, smoothed), corrections)
    if method == "lwr":
        counts = walk_state_matrix(NF_STATE, phases, smoothed)
        return fit_lwr(phases, counts, corrections, cycle_length=cycle_length)
    raise ValueError(f"method {method!r} is not one of {FIT_METHODS}")
