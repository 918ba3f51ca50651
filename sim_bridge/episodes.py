"""Walk episodes and the distance metric of thesis figure 4.17.

An episode puts the simulated Nao in its initial posture, runs a controller at 50 Hz until the
robot falls or the time cap is reached, and reports how far it walked. A controller is anything
with ``command(frame, tick) -> (26,)`` joint targets; it is given the robot's own sensors
(:class:`SensorFrame`) and never the ground truth, which only this runner reads.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, Protocol, runtime_checkable

import numpy as np

from robot_side.endpoints.protocol import GroundTruth, SensorFrame
from robot_side.walk.cycle import WalkCycle
from robot_side.walk.controller import DEFAULT_BLEND_TICKS, MCWalkController

log = logging.getLogger(__name__)

# The uncertainty levels an episode may name (sim_bridge.walk_uncertainty defines them).
from sim_bridge.walk_uncertainty import UNCERTAINTY_LEVEL_NAMES as UNCERTAINTY_LEVELS  # noqa: E402


@runtime_checkable
class WalkController(Protocol):
    """What an episode drives: one (26,) body-order joint command per 20 ms tick.

    ``tick`` counts from 0 at the start of the episode; ``frame`` is what the robot's own
    sensors read at that tick.
    """

    def command(self, frame: SensorFrame, tick: int) -> np.ndarray: ...


@dataclass(frozen=True)
class EpisodeResult:
    """One episode: its seed, distance walked before falling (or at the cap), and the simulated time.

    ``cost_s``: where the episode's wall time went, in seconds: its build (``floor``, ``robot``,
    ``settle``) and its ticks (``actuation``, ``physics``: PyBullet's substeps, ``sensors``), as
    :class:`~sim_bridge.sim_endpoint.SimNaoEndpoint` counts them. Wall time, so not part of what
    the episode is: it is left out of comparisons and of :meth:`as_dict`.
    """

    seed: int
    distance_m: float
    fell: bool
    time_s: float
    cost_s: dict[str, float] = field(default_factory=dict, compare=False, repr=False)

    def as_dict(self) -> dict[str, Any]:
        # What the episode is: the fields its equality compares (cost_s is the wall clock's).
        return {f.name: getattr(self, f.name) for f in fields(self) if f.compare}


# Called once per tick with (tick, frame, command, ground truth after the step; None when the
# episode was told its observer does not look at it).
TickObserver = Callable[[int, SensorFrame, np.ndarray, GroundTruth | None], None]


def engine_stand_pose_rad() -> np.ndarray:
    """The engine's initial posture, shared by every controller so runs start alike."""
    from sim_bridge.walk_engine.engine import ZmpWalkEngine

    return ZmpWalkEngine().stand_pose_rad()


def run_episode(
    controller: WalkController,
    *,
    seed: int,
    uncertainty: Any = "default",
    max_seconds: float = 60.0,
    initial_posture_rad: np.ndarray | None = None,
    observer: TickObserver | None = None,
    observe_truth: bool = True,
    endpoint_options: dict[str, Any] | None = None,
) -> EpisodeResult:
    """Run ``controller`` on a fresh simulated Nao until it falls or ``max_seconds`` pass.

    ``uncertainty`` is a level name or anything ``sim_bridge.walk_uncertainty.resolve_uncertainty``
    takes (a config, or a table such as ``{"level": "default", "push_impulse_ns": 0.8}``).
    ``observe_truth`` False: the observer is handed None for the ground truth, and each tick
    reads only the torso (fall and distance), not the whole body's centre of mass.
    """
    from sim_bridge.sim_endpoint import SimNaoEndpoint

    if isinstance(uncertainty, str) and uncertainty not in UNCERTAINTY_LEVELS:
        raise ValueError(f"uncertainty {uncertainty!r} is not one of {UNCERTAINTY_LEVELS}")
    posture = engine_stand_pose_rad() if initial_posture_rad is None else np.asarray(initial_posture_rad)
    endpoint = SimNaoEndpoint(
        seed=seed, uncertainty=uncertainty, initial_joint_positions_rad=posture, **(endpoint_options or {})
    )
    period_s = float(endpoint.period_s)
    max_ticks = int(round(max_seconds / period_s))
    fell = False
    ticks = 0
    distance = 0.0
    full_truth = observer is not None and observe_truth
    truth: GroundTruth | None = None
    with endpoint:
        for tick in range(max_ticks):
            frame = endpoint.read_sensors()
            command = np.asarray(controller.command(frame, tick), dtype=float)
            endpoint.command_joints(command)
            endpoint.step_tick()
            if full_truth:
                truth = endpoint.ground_truth()
                fallen, distance = truth.fallen, float(truth.distance_walked_m)
            else:
                fallen, distance = endpoint.walk_progress()
            ticks = tick + 1
            if observer is not None:
                observer(tick, frame, command, truth)
            if fallen:
                fell = True
                break
    spent_ns = {**endpoint.build_cost_ns, **endpoint.tick_cost_ns}
    return EpisodeResult(seed=int(seed), distance_m=distance, fell=fell, time_s=round(ticks * period_s, 6),
                         cost_s={part: ns / 1e9 for part, ns in spent_ns.items()})


def open_loop_controller(cycle: WalkCycle, *, start_posture_rad: np.ndarray,
                         blend_ticks: int = DEFAULT_BLEND_TICKS) -> MCWalkController:
    """Open-loop playback of a walk cycle as an episode controller (the walk's M+C model alone).

    The walk controller without a policy or a teacher: it first blends from the initial posture
    into the cycle's first row over ``blend_ticks`` so the robot does not fall at once, then
    plays wc(t) in a loop; the sensors change nothing.
    """
    return MCWalkController(cycle, start_posture_rad=start_posture_rad, blend_ticks=blend_ticks)


def make_controller(kind: str, *, cycle: WalkCycle | None = None) -> WalkController:
    """The controllers ``mrmc walk run`` knows: ``engine`` (the black box) or ``openloop``."""
    if kind == "engine":
        from sim_bridge.walk_engine.engine import EngineParams, ZmpWalkEngine

        return ZmpWalkEngine(EngineParams().with_feedback(True))
    if kind == "openloop":
        if cycle is None:
            raise ValueError("openloop needs a walk cycle")
        return open_loop_controller(cycle, start_posture_rad=engine_stand_pose_rad())
    raise ValueError(f"unknown controller {kind!r}")


def summarize(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    """The JSON object of ``mrmc walk run --json``."""
    distances = [r.distance_m for r in results]
    return {
        "runs": [r.as_dict() for r in results],
        "mean_distance_m": float(np.mean(distances)) if distances else 0.0,
        "max_distance_m": float(np.max(distances)) if distances else 0.0,
        "fall_fraction": float(np.mean([r.fell for r in results])) if results else 0.0,
    }


def run_episodes(
    controller_factory: Callable[[], WalkController],
    *,
    runs: int,
    seed: int,
    uncertainty: str = "default",
    max_seconds: float = 60.0,
) -> list[EpisodeResult]:
    """``runs`` episodes with seeds seed, seed+1, ...; a fresh controller for each."""
    results = []
    for i in range(runs):
        result = run_episode(controller_factory(), seed=seed + i, uncertainty=uncertainty, max_seconds=max_seconds)
        log.info(
            "run %d/%d seed %d: %.2f m in %.1f s%s",
            i + 1, runs, result.seed, result.distance_m, result.time_s, " (fell)" if result.fell else "",
        )
        results.append(result)
    return results
