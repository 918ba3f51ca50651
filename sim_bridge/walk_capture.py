"""Walk-cycle capture (thesis 4.2.1): an open-loop walk cycle from the black-box engine.

The engine walks forward at constant speed N times on the simulated Nao (default uncertainty,
so the sensor model has the variance of real walks). Walks that fell are discarded. From the
rest, every steady-state cycle (after ``skip_cycles`` start-up cycles) gives one sample per phase
t of the joint commands D_j(t) and the sensor readings S(t); the walk cycle is
wc_j(t) = mean(D_j(t)) and the sensor model is N(mu_s(t), sigma_s(t)) over MODEL_SENSOR_NAMES.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from robot_side.common.validation import check_fields, ranged
from robot_side.endpoints.protocol import GroundTruth, SensorFrame
from robot_side.link.vocabulary import model_sensor_vector
from robot_side.walk.cycle import WalkCycle
from sim_bridge.episodes import run_episode
from sim_bridge.walk_uncertainty import resolve_uncertainty
from sim_bridge.walk_engine.engine import EngineParams, ZmpWalkEngine

log = logging.getLogger(__name__)

CAPTURE_FORMAT_NOTE = "wc_j(t) = mean joint command per phase; mu_s, sigma_s per phase (thesis 4.2.1)"


@dataclass(frozen=True)
class CaptureConfig:
    """What ``mrmc walk capture`` does.

    Attributes:
        walks: walks that did not fall to record.
        seed: walk i runs with seed + i (further seeds replace walks that fell).
        seconds: simulated length of each walk.
        skip_cycles: start-up cycles left out of the fit.
        uncertainty: the simulator's uncertainty level during capture (a level name, or
            anything ``resolve_uncertainty`` takes).
        max_attempts: give up after this many walks in all.
    """

    walks: int = ranged(6, 1, None, "walks")
    seed: int = 1000
    seconds: float = ranged(16.0, 0.0, None, "simulated s", low_open=True)
    skip_cycles: int = ranged(3, 0, None, "cycles")
    uncertainty: Any = "default"
    max_attempts: int = 0  # 0: 3 * walks

    def __post_init__(self) -> None:
        check_fields(self)


class _Recorder:
    def __init__(self, engine: ZmpWalkEngine) -> None:
        self.engine = engine
        self.commands: list[np.ndarray] = []
        self.sensors: list[np.ndarray] = []

    def __call__(self, tick: int, frame: SensorFrame, command: np.ndarray, truth: GroundTruth) -> None:
        self.commands.append(command.copy())
        self.sensors.append(model_sensor_vector(frame))

    def steady_cycles(self, skip_cycles: int) -> tuple[np.ndarray, np.ndarray]:
        """(cycles, T, 26) commands and (cycles, T, 7) sensors of the complete steady-state cycles."""
        t_len = self.engine.cycle_ticks
        start = self.engine.params.gait.walk_start_tick + skip_cycles * t_len
        n = max(0, (len(self.commands) - start) // t_len)
        cmd = np.array(self.commands[start : start + n * t_len]).reshape(n, t_len, -1)
        sen = np.array(self.sensors[start : start + n * t_len]).reshape(n, t_len, -1)
        return cmd, sen


def capture_cycle(config: CaptureConfig, params: EngineParams | None = None, *, command_line: str = "") -> WalkCycle:
    """Record the engine's walks and fit the walk cycle and its sensor model."""
    params = params or EngineParams().with_feedback(True)
    max_attempts = config.max_attempts or 3 * config.walks
    cmds, sens, used, fell = [], [], [], []
    attempt = 0
    while len(used) < config.walks and attempt < max_attempts:
        seed = config.seed + attempt
        attempt += 1
        engine = ZmpWalkEngine(params)
        recorder = _Recorder(engine)
        result = run_episode(
            engine, seed=seed, uncertainty=config.uncertainty, max_seconds=config.seconds,
            initial_posture_rad=engine.stand_pose_rad(), observer=recorder,
        )
        if result.fell:
            fell.append(seed)
            log.info("walk seed %d fell after %.1f s; discarded", seed, result.time_s)
            continue
        c, s = recorder.steady_cycles(config.skip_cycles)
        if c.shape[0] == 0:
            raise ValueError(f"{config.seconds} s is too short for a steady-state cycle after {config.skip_cycles} start-up cycles")
        cmds.append(c)
        sens.append(s)
        used.append(seed)
        log.info("walk seed %d: %.2f m, %d steady cycles (%d/%d walks)", seed, result.distance_m, c.shape[0], len(used), config.walks)
    if len(used) < config.walks:
        raise RuntimeError(f"only {len(used)} of {config.walks} walks stayed up in {attempt} attempts (fell: {fell})")
    all_cmd = np.concatenate(cmds)
    all_sen = np.concatenate(sens)
    provenance = {
        "made_by": "mrmc walk capture",
        "command": command_line,
        "method": CAPTURE_FORMAT_NOTE,
        "engine": "sim_bridge.walk_engine.engine:ZmpWalkEngine",
        "engine_params": params.as_dict(),
        "seed": config.seed,
        "seconds_per_walk": config.seconds,
        "uncertainty": config.uncertainty if isinstance(config.uncertainty, str) else "custom",
        "uncertainty_config": resolve_uncertainty(config.uncertainty).to_dict(),
        "skip_cycles": config.skip_cycles,
        "walks_requested": config.walks,
        "walks_used": len(used),
        "seeds_used": used,
        "seeds_fell": fell,
        "cycles_used": int(all_cmd.shape[0]),
        "cycle_ticks": int(all_cmd.shape[1]),
        "phase_0": "start of the first single support (left foot)",
    }
    return WalkCycle(
        commands_rad=all_cmd.mean(axis=0),
        sensor_mean=all_sen.mean(axis=0),
        sensor_std=all_sen.std(axis=0),
        period_s=params.gait.period_s,
        # JSON-normalised (tuples -> lists) so a saved file's provenance equals this one.
        provenance=json.loads(json.dumps(provenance)),
    )
