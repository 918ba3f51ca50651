"""The autonomous M+C walk controller (thesis figs. 4.15 and 4.16).

Per tick: smooth the sensors (running mean, window 5) -> the model's action wc(t) ->
the gate (every N-th tick, or only when a smoothed sensor leaves mu_s(t) +- K sigma_s(t)) ->
if open, the correction policy's answer for the walk state -> reuse: a = a_model (+) a_corr,
where (+) is the joint-space mapping (eqs. 4.1/4.2) or the task-space one (FK, feet offsets,
IK) -> the (26,) command. The controller reads only :class:`SensorFrame` (never ground truth).

Two layers so both callers share one implementation:

- :class:`CorrectionApplier`: policy + gate + mapping on (model action, smoothed sensors,
  phase, tick). The daemon owns its playback and smoothing and calls this per tick
  (``mrmc robot --policy``).
- :class:`MCWalkController`: playback + smoothing + applier, ``command(frame, tick) -> (26,)``
  as ``sim_bridge.episodes.WalkController`` wants, for fast in-process episodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robot_side.endpoint import SensorFrame
from robot_side.mc.correction import CorrectionPolicy, load_policy
from robot_side.mc.reuse import (
    AdditiveReuse,
    AnomalyGate,
    EveryNthTick,
    Reuse,
    ReuseContext,
)
from robot_side.smoothing import RunningMean
from robot_side.walk.cycle import MODEL_SENSOR_NAMES, WalkCycle, load_cycle
from robot_side.walk.joint_space import SIGNAL_NAMES, joint_space_deltas
from robot_side.walk.playback import OpenLoopPlayback
from robot_side.walk.policies import WalkStateBuilder, policy_space
from robot_side.walk.task_space import task_space_command

GATES: tuple[str, ...] = ("every_nth", "anomaly", "always")
SMOOTHING_WINDOW = 5
# Thesis 4.5: the correction is applied twice a 52-tick cycle (N = 26) and gated at K = 3.
DEFAULT_EVERY_N_TICKS = 26
DEFAULT_K_SIGMA = 3.0
# The anomaly test watches the sensors of the state <t, AccX, AccY> (thesis 4.1.4).
DEFAULT_ANOMALY_SENSORS: tuple[str, ...] = ("AccelerometerX", "AccelerometerY")


def sensor_vector(frame: SensorFrame) -> np.ndarray:
    """The (7,) ``MODEL_SENSOR_NAMES`` values of a frame (the daemon's ``model_sensor_vector``)."""
    return np.concatenate([
        np.asarray(frame.accelerometer_mps2, dtype=float),
        np.asarray(frame.gyroscope_radps, dtype=float)[:2],
        np.asarray(frame.torso_angle_rad, dtype=float),
    ])


@dataclass(frozen=True)
class ControllerStep:
    """What the controller did on one tick (for logs and tests).

    Attributes:
        command: (26,) final body-order command.
        model_action: (26,) wc(t) (or the blend posture during the start blend).
        phase: walk phase t of ``model_action`` (-1 during the blend).
        gate_open: the gate let a correction through on this tick.
        correction: the policy's answer when asked (gate open): (4,) or None = no opinion;
            None also when the gate was closed (``gate_open`` tells which).
        applied: a correction changed the command.
        applied_signals: (4,) the applied correction, zeros when none was applied.
        joint_deltas: (26,) command - model_action.
        sensors: (7,) the smoothed sensors of this tick (``MODEL_SENSOR_NAMES``).
    """

    command: np.ndarray
    model_action: np.ndarray
    phase: int
    gate_open: bool
    correction: np.ndarray | None
    applied: bool
    applied_signals: np.ndarray
    joint_deltas: np.ndarray
    sensors: np.ndarray | None = None


class CorrectionApplier:
    """A correction policy, a gate and the policy's space mapping, per tick.

    Args:
        policy: a walk policy (its ``action_names`` say joint or task space); None runs the
            model alone (cases (a) and (d)).
        cycle: the walk cycle, for the per-phase sensor model mu_s(t), sigma_s(t).
        gate: ``"every_nth"`` (fixed interval), ``"anomaly"`` (outside mu +- K sigma) or
            ``"always"``.
        every_n_ticks: N of the fixed-interval gate (26 in the thesis).
        hold: with ``"every_nth"``, keep applying the N-th tick's correction until the next
            N-th tick instead of only on that tick (see :class:`EveryNthTick`).
        k_sigma: K of the anomaly gate (3 in the thesis).
        anomaly_sensors: the ``MODEL_SENSOR_NAMES`` the anomaly test watches.
        band: ``"smoothed"`` (default) compares the smoothed sensors with mu_s(t) passed through
            the same causal running mean (window ``smoothing_window``), so the smoother's lag of
            (window - 1) / 2 ticks is not itself an anomaly; ``"raw"`` uses mu_s(t) as captured.
            sigma_s(t) is the captured one either way (the smoothed signal varies less, so the
            band is, if anything, generous).
        smoothing_window: the running mean's window, for ``band="smoothed"``.
        max_abs: optional clip of each correction component (rad or m) before it is applied.
    """

    def __init__(self, policy: CorrectionPolicy | None, cycle: WalkCycle, *, gate: str = "every_nth",
                 every_n_ticks: int = DEFAULT_EVERY_N_TICKS, hold: bool = False, k_sigma: float = DEFAULT_K_SIGMA,
                 anomaly_sensors: Sequence[str] = DEFAULT_ANOMALY_SENSORS, band: str = "smoothed",
                 smoothing_window: int = SMOOTHING_WINDOW, max_abs: float | None = None) -> None:
        if gate not in GATES:
            raise ValueError(f"gate {gate!r} is not one of {GATES}")
        self.policy = policy
        self.cycle = cycle
        self.gate = gate
        self.max_abs = None if max_abs is None else float(max_abs)
        self.space = "joint" if policy is None else policy_space(policy)
        self._state = None if policy is None else WalkStateBuilder(policy.state_names)
        combine = _combine_joint if self.space == "joint" else _combine_task
        inner = AdditiveReuse(combine)
        if gate == "every_nth":
            self.reuse: Reuse = EveryNthTick(inner, every_n_ticks, hold=hold)
        elif gate == "anomaly":
            unknown = [s for s in anomaly_sensors if s not in MODEL_SENSOR_NAMES]
            if unknown:
                raise ValueError(f"anomaly_sensors {unknown} are not in {MODEL_SENSOR_NAMES}")
            if band not in ("smoothed", "raw"):
                raise ValueError(f"band {band!r} is not 'smoothed' or 'raw'")
            watch = [MODEL_SENSOR_NAMES.index(s) for s in anomaly_sensors]
            mu = smoothed_sensor_mean(cycle, smoothing_window) if band == "smoothed" else cycle.sensor_mean
            self.reuse = AnomalyGate(inner, mu, cycle.sensor_std, k_sigma, watch=watch)
        else:
            self.reuse = inner

    def gate_open(self, context: ReuseContext) -> bool:
        is_open = getattr(self.reuse, "is_open", None)
        return True if is_open is None else bool(is_open(context))

    def apply(self, model_action: np.ndarray, smoothed: np.ndarray, *, phase: int, tick: int) -> ControllerStep:
        """The command for this tick from the model's action and the smoothed sensors (7,)."""
        a_model = np.asarray(model_action, dtype=float)
        context = ReuseContext(tick=int(tick), phase=int(phase), sensors=smoothed)
        is_open = self.gate_open(context)
        a_corr = None
        if is_open and self.policy is not None:
            # The policy is asked only when the gate is open: its answer is not needed otherwise.
            a_corr = self.policy.correction(self._state(int(phase), smoothed))
            if a_corr is not None:
                a_corr = np.asarray(a_corr, dtype=float)
                if self.max_abs is not None:
                    a_corr = np.clip(a_corr, -self.max_abs, self.max_abs)
        # Reuse runs on every tick (a closed gate returns the model's action, or a held one).
        result = self.reuse.reuse(context, a_model, a_corr)
        command, applied = np.array(result.action, dtype=float), result.applied
        used = result.correction
        signals = np.asarray(used, dtype=float) if (applied and used is not None) else np.zeros(len(SIGNAL_NAMES))
        return ControllerStep(command=command, model_action=a_model, phase=int(phase), gate_open=is_open,
                              correction=a_corr, applied=applied, applied_signals=signals,
                              joint_deltas=command - a_model, sensors=np.array(smoothed, dtype=float))


def smoothed_sensor_mean(cycle: WalkCycle, window: int = SMOOTHING_WINDOW) -> np.ndarray:
    """mu_s(t) through the causal running mean: the mean of mu_s(t - window + 1 .. t), cyclic."""
    mu = np.asarray(cycle.sensor_mean, dtype=float)
    return np.mean([np.roll(mu, i, axis=0) for i in range(int(window))], axis=0)


def _combine_joint(a_model: np.ndarray, a_corr: np.ndarray) -> np.ndarray:
    return a_model + joint_space_deltas(a_corr)


def _combine_task(a_model: np.ndarray, a_corr: np.ndarray) -> np.ndarray:
    return task_space_command(a_model, a_corr)


class MCWalkController:
    """Model (open-loop playback) + smoothing + correction applier: an episode's controller.

    ``command(frame, tick)`` matches ``sim_bridge.episodes.WalkController``. Like the
    episodes' ``PlaybackController`` it first blends from ``start_posture_rad`` into wc(0)
    over ``blend_ticks`` (no correction meanwhile; the smoother warms up), then plays the
    cycle with corrections. The gate's tick counts walking ticks, so with N = 26 the
    fixed-interval correction lands on phases 0 and 26 of a 52-tick cycle.

    Args:
        cycle: the walk cycle (the model, and the sensor model for the anomaly gate).
        policy: a walk policy or None (open loop).
        start_posture_rad: (26,) posture to blend from; None: no blend.
        blend_ticks: ticks of the start blend.
        keep_steps: keep every ``ControllerStep`` in ``self.steps`` (for tests and review).
        **applier_options: ``gate`` (default: :func:`thesis_gate`), ``every_n_ticks``, ``hold``, ``k_sigma``, ``anomaly_sensors``,
            ``max_abs`` of :class:`CorrectionApplier`.
    """

    def __init__(self, cycle: WalkCycle, policy: CorrectionPolicy | None = None, *,
                 start_posture_rad: np.ndarray | None = None, blend_ticks: int = 50,
                 smoothing_window: int = SMOOTHING_WINDOW, keep_steps: bool = False, **applier_options) -> None:
        self.playback = OpenLoopPlayback(cycle)
        self.smoother = RunningMean(len(MODEL_SENSOR_NAMES), window=smoothing_window)
        applier_options.setdefault("smoothing_window", smoothing_window)
        applier_options.setdefault("gate", thesis_gate(policy))
        self.applier = CorrectionApplier(policy, cycle, **applier_options)
        self._start = None if start_posture_rad is None else np.asarray(start_posture_rad, dtype=float)
        self._blend_ticks = 0 if start_posture_rad is None else int(blend_ticks)
        self._walk_ticks = 0
        self.last_step: ControllerStep | None = None
        self.steps: list[ControllerStep] | None = [] if keep_steps else None

    def step(self, frame: SensorFrame, tick: int) -> ControllerStep:
        smoothed = self.smoother.update(sensor_vector(frame))
        if tick < self._blend_ticks:
            a = 0.5 - 0.5 * np.cos(np.pi * (tick + 1) / self._blend_ticks)
            pose = (1.0 - a) * self._start + a * self.playback.command()
            step = ControllerStep(command=pose, model_action=pose, phase=-1, gate_open=False, correction=None,
                                  applied=False, applied_signals=np.zeros(len(SIGNAL_NAMES)),
                                  joint_deltas=np.zeros_like(pose), sensors=smoothed)
        else:
            phase = self.playback.phase
            step = self.applier.apply(self.playback.command(), smoothed, phase=phase, tick=self._walk_ticks)
            self.playback.advance()
            self._walk_ticks += 1
        self.last_step = step
        if self.steps is not None:
            self.steps.append(step)
        return step

    def command(self, frame: SensorFrame, tick: int) -> np.ndarray:
        return self.step(frame, tick).command


def thesis_gate(policy: CorrectionPolicy | None) -> str:
    """The gate the thesis pairs with a policy's space: joint -> every N-th tick (cases b, c),
    task -> anomaly-gated (case e)."""
    if policy is None:
        return "every_nth"
    return "every_nth" if policy_space(policy) == "joint" else "anomaly"


def load_applier(policy_path: str | Path | None, cycle: WalkCycle, *, gate: str | None = None,
                 **applier_options) -> CorrectionApplier:
    """The daemon's entry point: a :class:`CorrectionApplier` for a policy file (None: model only).

    ``gate`` None picks :func:`thesis_gate` for the policy. Raises
    :class:`robot_side.mc.correction.PolicyFileError` for a bad file, ValueError for a policy
    whose actions are not a walk space or whose state the walk cannot build.
    """
    policy = None if policy_path is None else load_policy(policy_path)
    return CorrectionApplier(policy, cycle, gate=thesis_gate(policy) if gate is None else gate, **applier_options)


def load_controller(cycle_path: str | Path, policy_path: str | Path | None = None, **options) -> MCWalkController:
    """An :class:`MCWalkController` from a cycle file and an optional policy file."""
    policy = None if policy_path is None else load_policy(policy_path)
    options.setdefault("gate", thesis_gate(policy))
    return MCWalkController(load_cycle(cycle_path), policy, **options)
