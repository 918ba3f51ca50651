"""The walk controller: model + correction + reuse, one step per control tick (thesis 4.2-4.5).

One object for every caller -- the robot daemon (live teacher, or the learned policy with
``mrmc robot --policy``), in-process episodes and experiments, and teaching sessions::

    step(frame, teacher_correction | None, tick) -> ControllerStep

Per tick (figs. 4.15 and 4.16):

1. smooth the model sensors (:mod:`robot_side.walk.smoothing`, the thesis's window);
2. during the start blend (the first ``blend_ticks``): the blend from the start posture into
   wc(0), nothing applied;
3. the model's action wc(t) (:class:`~robot_side.walk.playback.OpenLoopPlayback`);
4. the correction: the teacher's when one is given (the teacher overrides the policy), else
   the policy's answer for the walk state, asked only when its gate is open;
5. reuse (:mod:`robot_side.mc.reuse`): a = a_model (+) a_corr, where (+) is the joint-space
   mapping (eqs. 4.1/4.2) or the task-space one (FK, feet offsets, IK), gated
   -- the teacher's by :class:`EveryNthTick` with fig. 4.15's interval (1: every tick);
   -- the policy's by :class:`EveryNthTick` (N = 26), :class:`AnomalyGate` (K = 3) or not at all;
6. the phase advances.

The reuse gates count *walking* ticks: ``tick - blend_ticks`` (the daemon has no blend, so its
own tick). The controller reads only :class:`SensorFrame` (never ground truth). Safety (joint
limits, speed, the fall and stop posture) is the caller's next stage; :meth:`hold` is the
controller's tick while safety holds a posture: it smooths, applies nothing and keeps the phase.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robot_side.common.validation import ConfigError
from robot_side.endpoints.protocol import SensorFrame
from robot_side.mc.correction import CorrectionPolicy, load_policy
from robot_side.mc.reuse import (
    AdditiveReuse,
    AnomalyGate,
    EveryNthTick,
    Reuse,
    ReuseContext,
    Reused,
)
from robot_side.walk.smoothing import SMOOTHING_WINDOW, RunningMean
from robot_side.link.vocabulary import CORRECTION_SPACES, MODEL_SENSOR_NAMES, model_sensor_vector, signal_names
from robot_side.walk.cycle import WalkCycle, load_cycle, resolve_cycle
from robot_side.walk.joint_space import joint_space_deltas
from robot_side.walk.playback import OpenLoopPlayback, blend_in
from robot_side.walk.policies import WalkStateBuilder, policy_space
from robot_side.walk.task_space import task_space_command

if TYPE_CHECKING:
    from robot_side.config import DaemonConfig

log = logging.getLogger(__name__)

GATES: tuple[str, ...] = ("every_nth", "anomaly", "always")
# Thesis 4.5: the policy's correction is applied twice a 52-tick cycle (N = 26) and gated at K = 3.
DEFAULT_EVERY_N_TICKS = 26
DEFAULT_K_SIGMA = 3.0
# The anomaly test watches the sensors of the state <t, AccX, AccY> (thesis 4.1.4).
DEFAULT_ANOMALY_SENSORS: tuple[str, ...] = ("AccelerometerX", "AccelerometerY")
# About a second (50 ticks at 50 Hz) from a standing posture into wc(0).
DEFAULT_BLEND_TICKS = 50
# Who supplied the correction of a step (ControllerStep.source).
SOURCES: tuple[str, ...] = ("teacher", "policy")


@dataclass(frozen=True)
class ControllerStep:
    """What the controller did on one tick (for logs and tests).

    Attributes:
        command: (26,) final body-order command (before the caller's safety stage).
        model_action: (26,) wc(t) (or the blend posture, or the posture safety holds).
        phase: walk phase t of ``model_action`` (-1 during the start blend).
        gate_open: the gate of the correction's source let it through on this tick.
        correction: the correction offered this tick, after the robot-side bound: the
            teacher's, or the policy's answer when asked (None: no opinion, or not asked --
            ``gate_open`` tells which).
        applied: a correction changed the command.
        applied_signals: (4,) the applied correction, zeros when none was applied.
        joint_deltas: (26,) command - model_action.
        sensors: (7,) the smoothed sensors of this tick (``MODEL_SENSOR_NAMES``); None when the
            caller gave no frame.
        source: "teacher", "policy" or None (model alone): whose correction was considered.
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
    source: str | None = None


def space_mapping(space: str) -> AdditiveReuse:
    """The additive reuse a = a_model (+) a_corr of a correction space (joint or task)."""
    if space not in CORRECTION_SPACES:
        raise ValueError(f"correction space {space!r} is not one of {CORRECTION_SPACES}")
    return AdditiveReuse(_combine_joint if space == "joint" else _combine_task)


def _combine_joint(a_model: np.ndarray, a_corr: np.ndarray) -> np.ndarray:
    return a_model + joint_space_deltas(a_corr)


def _combine_task(a_model: np.ndarray, a_corr: np.ndarray) -> np.ndarray:
    return task_space_command(a_model, a_corr)


def smoothed_sensor_mean(cycle: WalkCycle, window: int = SMOOTHING_WINDOW) -> np.ndarray:
    """mu_s(t) through the causal running mean: the mean of mu_s(t - window + 1 .. t), cyclic."""
    mu = np.asarray(cycle.sensor_mean, dtype=float)
    return np.mean([np.roll(mu, i, axis=0) for i in range(int(window))], axis=0)


def policy_reuse(space: str, cycle: WalkCycle, *, gate: str, every_n_ticks: int = DEFAULT_EVERY_N_TICKS,
                 hold: bool = False, k_sigma: float = DEFAULT_K_SIGMA,
                 anomaly_sensors: Sequence[str] = DEFAULT_ANOMALY_SENSORS, band: str = "smoothed",
                 smoothing_window: int = SMOOTHING_WINDOW) -> Reuse:
    """The policy's reuse: the space's mapping behind ``gate``.

    Args:
        gate: ``"every_nth"`` (fixed interval), ``"anomaly"`` (outside mu +- K sigma) or ``"always"``.
        every_n_ticks: N of the fixed-interval gate (26 in the thesis).
        hold: with ``"every_nth"``, keep applying the N-th tick's correction until the next
            N-th tick instead of only on that tick (see :class:`EveryNthTick`).
        k_sigma: K of the anomaly gate (3 in the thesis).
        anomaly_sensors: the ``MODEL_SENSOR_NAMES`` the anomaly test watches.
        band: ``"smoothed"`` (default) compares the smoothed sensors with mu_s(t) passed through
            the same causal running mean, so the smoother's lag of (window - 1) / 2 ticks is not
            itself an anomaly; ``"raw"`` uses mu_s(t) as captured. sigma_s(t) is the captured one
            either way (the smoothed signal varies less, so the band is, if anything, generous).
        smoothing_window: the running mean's window, for ``band="smoothed"``.
    """
    if gate not in GATES:
        raise ValueError(f"gate {gate!r} is not one of {GATES}")
    inner = space_mapping(space)
    if gate == "every_nth":
        return EveryNthTick(inner, every_n_ticks, hold=hold)
    if gate == "anomaly":
        unknown = [s for s in anomaly_sensors if s not in MODEL_SENSOR_NAMES]
        if unknown:
            raise ValueError(f"anomaly_sensors {unknown} are not in {MODEL_SENSOR_NAMES}")
        if band not in ("smoothed", "raw"):
            raise ValueError(f"band {band!r} is not 'smoothed' or 'raw'")
        watch = [MODEL_SENSOR_NAMES.index(s) for s in anomaly_sensors]
        mu = smoothed_sensor_mean(cycle, smoothing_window) if band == "smoothed" else cycle.sensor_mean
        return AnomalyGate(inner, mu, cycle.sensor_std, k_sigma, watch=watch)
    return inner


def thesis_gate(policy: CorrectionPolicy | None) -> str:
    """The gate the thesis pairs with a policy's space: joint -> every N-th tick (cases b, c),
    task -> anomaly-gated (case e)."""
    if policy is None:
        return "every_nth"
    return "every_nth" if policy_space(policy) == "joint" else "anomaly"


def _bounded(correction: np.ndarray, max_abs: float | None) -> np.ndarray:
    return correction if max_abs is None else np.clip(correction, -max_abs, max_abs)


class MCWalkController:
    """The walk's M+C controller (module docstring): playback, smoothing, the start blend and the
    reuse of the teacher's and the policy's corrections.

    ``command(frame, tick)`` is :meth:`step` without a teacher, the episode protocol
    (``sim_bridge.episodes.WalkController``).

    Args:
        cycle: the walk cycle (the model, and the sensor model of the anomaly gate).
        policy: a walk policy (its ``action_names`` say joint or task space) or None: the model
            alone unless a teacher corrects.
        gate: the policy's gate (:func:`policy_reuse`); None: :func:`thesis_gate`.
        every_n_ticks, hold, k_sigma, anomaly_sensors, band: the policy's gate options
            (:func:`policy_reuse`).
        max_abs: clip of each policy correction component (rad or m) before it is applied.
        teacher_space: the space of the teacher's corrections ("joint" or "task").
        teacher_every_n_ticks: fig. 4.15's correction interval (``timestep MOD correctioninterval = 0``): the
            teacher's correction is applied on every n-th tick and is 0 on the others.
        teacher_gain: robot-side factor on the teacher's values (teleop applied the teacher's gamma).
        teacher_max_abs: the teacher's values (after the gain) are clipped to +- this (None: not).
        start_posture_rad: (26,) posture to blend from; None: no blend.
        blend_ticks: ticks of the start blend.
        smoothing_window: the running mean's window.
        keep_steps: keep every ``ControllerStep`` in ``self.steps`` (for tests and review).
    """

    def __init__(self, cycle: WalkCycle, policy: CorrectionPolicy | None = None, *, gate: str | None = None,
                 every_n_ticks: int = DEFAULT_EVERY_N_TICKS, hold: bool = False, k_sigma: float = DEFAULT_K_SIGMA,
                 anomaly_sensors: Sequence[str] = DEFAULT_ANOMALY_SENSORS, band: str = "smoothed",
                 max_abs: float | None = None, teacher_space: str = "joint", teacher_every_n_ticks: int = 1,
                 teacher_gain: float = 1.0, teacher_max_abs: float | None = None,
                 start_posture_rad: np.ndarray | None = None, blend_ticks: int = DEFAULT_BLEND_TICKS,
                 smoothing_window: int = SMOOTHING_WINDOW, keep_steps: bool = False) -> None:
        self.playback = OpenLoopPlayback(cycle)
        self.smoother = RunningMean(len(MODEL_SENSOR_NAMES), window=smoothing_window)
        self.policy = policy
        self.gate = thesis_gate(policy) if gate is None else gate
        self.space = "joint" if policy is None else policy_space(policy)
        self._state = None if policy is None else WalkStateBuilder(policy.state_names)
        self.max_abs = None if max_abs is None else float(max_abs)
        self.policy_reuse = policy_reuse(self.space, cycle, gate=self.gate, every_n_ticks=every_n_ticks, hold=hold,
                                         k_sigma=k_sigma, anomaly_sensors=anomaly_sensors, band=band,
                                         smoothing_window=smoothing_window)
        self.teacher_space = teacher_space
        self.teacher_signals = signal_names(teacher_space)
        self.teacher_reuse = EveryNthTick(space_mapping(teacher_space), teacher_every_n_ticks)
        self.teacher_gain = float(teacher_gain)
        self.teacher_max_abs = None if teacher_max_abs is None else float(teacher_max_abs)
        self._start = None if start_posture_rad is None else np.asarray(start_posture_rad, dtype=float)
        self.blend_ticks = 0 if start_posture_rad is None else int(blend_ticks)
        self.last_step: ControllerStep | None = None
        self.steps: list[ControllerStep] | None = [] if keep_steps else None

    @property
    def cycle(self) -> WalkCycle:
        """The walk cycle being played."""
        return self.playback.cycle

    @property
    def phase(self) -> int:
        """The walk phase t the next walking step plays."""
        return self.playback.phase

    def revise_cycle(self, cycle: WalkCycle) -> None:
        """Play ``cycle`` (advice, thesis fig. 4.4) from the same phase on.

        The sensor model stays the one the policy's gate was built from: advice changes the
        commands only (:meth:`WalkCycle.with_commands`).
        """
        self.playback = OpenLoopPlayback(cycle, phase=self.playback.phase)

    def teacher_values(self, values: Sequence[float] | np.ndarray) -> np.ndarray:
        """The teacher's values as the robot applies them: times the gain, within the bound."""
        return _bounded(np.asarray(values, dtype=float) * self.teacher_gain, self.teacher_max_abs)

    def _smooth(self, frame: SensorFrame | None) -> np.ndarray | None:
        return None if frame is None else self.smoother.update(model_sensor_vector(frame))

    def step(self, frame: SensorFrame | None, teacher_correction: Sequence[float] | np.ndarray | None, tick: int,
             *, frame_valid: bool = True) -> ControllerStep:
        """The command for tick ``tick``.

        Args:
            frame: the robot's sensors this tick (None: none read; the model needs none, a
                policy then has nothing to go on and is not asked).
            teacher_correction: the teacher's values while the teacher intervenes (in
                ``teacher_space``'s signal order, before the robot-side gain), None otherwise.
            tick: the caller's tick, from 0.
            frame_valid: False when ``frame`` is the last valid one standing in for a faulty
                reading: it is smoothed, and no correction is applied (never control from a
                faulty frame).
        """
        smoothed = self._smooth(frame)
        if tick < self.blend_ticks:
            pose = blend_in(self._start, self.playback.command(), tick, self.blend_ticks)
            return self._keep(ControllerStep(
                command=pose, model_action=pose, phase=-1, gate_open=False, correction=None, applied=False,
                applied_signals=np.zeros(len(self.teacher_signals)), joint_deltas=np.zeros_like(pose),
                sensors=smoothed))
        phase = self.playback.phase
        a_model = self.playback.command()
        context = ReuseContext(tick=int(tick) - self.blend_ticks, phase=phase, sensors=smoothed)
        # The teacher overrides the policy; a faulty frame gets neither (never control from it).
        source = None
        if frame_valid and teacher_correction is not None:
            source = "teacher"
        elif frame_valid and self.policy is not None and smoothed is not None:
            source = "policy"
        a_corr = None
        if source is None:
            is_open, result = False, Reused(a_model, applied=False, gate_open=False)
        else:
            reuse = self.teacher_reuse if source == "teacher" else self.policy_reuse
            is_open = reuse.is_open(context)
            if source == "teacher":
                a_corr = self.teacher_values(teacher_correction)
            elif is_open:
                # The policy is asked only when the gate is open: its answer is not needed otherwise.
                answer = self.policy.correction(self._state(phase, smoothed))
                if answer is not None:
                    a_corr = _bounded(np.asarray(answer, dtype=float), self.max_abs)
            # Reuse runs on every tick (a closed gate returns the model's action, or a held one).
            result = reuse.reuse(context, a_model, a_corr)
        self.playback.advance()
        command, applied = np.array(result.action, dtype=float), result.applied
        used = result.correction
        signals = (np.asarray(used, dtype=float) if (applied and used is not None)
                   else np.zeros(len(self.teacher_signals)))
        return self._keep(ControllerStep(
            command=command, model_action=a_model, phase=phase, gate_open=is_open, correction=a_corr,
            applied=applied, applied_signals=signals, joint_deltas=command - a_model,
            sensors=None if smoothed is None else np.array(smoothed, dtype=float), source=source))

    def hold(self, frame: SensorFrame | None, posture_rad: np.ndarray) -> ControllerStep:
        """A tick while safety holds ``posture_rad`` (after a fall, during a stop): the sensors
        are smoothed, nothing is applied, the phase stays where the walk stopped."""
        smoothed = self._smooth(frame)
        posture = np.asarray(posture_rad, dtype=float)
        return self._keep(ControllerStep(
            command=posture, model_action=posture, phase=self.playback.phase, gate_open=False, correction=None,
            applied=False, applied_signals=np.zeros(len(self.teacher_signals)), joint_deltas=np.zeros(posture.shape),
            sensors=smoothed))

    def _keep(self, step: ControllerStep) -> ControllerStep:
        self.last_step = step
        if self.steps is not None:
            self.steps.append(step)
        return step

    def command(self, frame: SensorFrame | None, tick: int) -> np.ndarray:
        """The episode protocol: :meth:`step` without a teacher."""
        return self.step(frame, None, tick).command


def load_controller(cycle: WalkCycle | str | Path, policy_path: str | Path | None = None,
                    **options) -> MCWalkController:
    """An :class:`MCWalkController` for a cycle (or its file) and an optional policy file.

    The policy's gate defaults to :func:`thesis_gate`. Raises
    :class:`robot_side.mc.correction.PolicyFileError` for a bad file, ValueError for a policy
    whose actions are not a walk space or whose state the walk cannot build.
    """
    policy = None if policy_path is None else load_policy(policy_path)
    walk_cycle = cycle if isinstance(cycle, WalkCycle) else load_cycle(cycle)
    return MCWalkController(walk_cycle, policy, **options)


def controller_from_config(config: DaemonConfig, *, policy_path: str | Path | None = None) -> MCWalkController:
    """The daemon's controller: the cycle ``[walk] cycle`` names, the teacher's corrections as
    ``[correction]`` says, and with ``policy_path`` the correction policy (autonomous M+C, thesis
    figs. 4.15/4.16: asked when no teacher is intervening; a teacher who intervenes overrides it).

    Raises ConfigError for a ``[correction]`` the cycle cannot take.
    """
    cc = config.correction
    if cc.space not in CORRECTION_SPACES:
        raise ConfigError(f"{config.source}: [correction] space = {cc.space!r}: "
                          f"allowed values are {', '.join(CORRECTION_SPACES)}")
    cycle = resolve_cycle(config)
    n = cc.every_n_ticks
    if n > cycle.length:
        raise ConfigError(
            f"{config.source}: [correction] every_n_ticks = {n}: allowed range is 1 .. "
            f"{cycle.length} (T, the walk cycle's length)"
        )
    controller = load_controller(cycle, policy_path, teacher_space=cc.space, teacher_every_n_ticks=n,
                                 teacher_gain=cc.gain,
                                 teacher_max_abs=cc.max_abs_rad if cc.space == "joint" else cc.max_abs_m)
    period_s = 1.0 / config.loop.rate_hz
    if abs(cycle.period_s - period_s) > 1e-6:
        log.warning("walk cycle captured at %.3f s per tick, loop runs at %.3f s: playback speed differs",
                    cycle.period_s, period_s)
    return controller
