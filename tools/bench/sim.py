"""``mrmc bench sim``: real-time factor of the walking simulated Nao (DIRECT, default uncertainty).

The load is the shipped open-loop walk cycle when it exists, otherwise an in-place stepping
motion (alternate knee lifts with a hip-roll sway, one cycle per 52 ticks as the thesis's
walk), so contacts make and break as in a walk. RTF = simulated seconds / wall seconds of
the control loop (commands, physics, sensors; world building excluded). ``step_us_p50`` is
the median wall time of one physics substep.

Physics choice (see ``sim_bridge.sim_endpoint``): 250 Hz, 20 solver iterations, a 5 cm
carpet heightfield. Measured while choosing, this load on this 2-core machine shared with
other work: 500 Hz x 20 iterations gave an RTF of 5-6.5, 500 Hz x 30 iterations with a 3 cm
carpet about 4; 10 iterations, merged fixed links or no joint-limit constraints each saved
under 10 % of a substep (~0.24 ms); 250 Hz x 20 iterations gives about 12.
"""

from __future__ import annotations

import argparse
import json
import logging
import time

import numpy as np

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds to run")
    parser.add_argument("--uncertainty", choices=("none", "default"), default="default",
                        help="uncertainty level of the simulated world (default default)")
    parser.add_argument("--physics-hz", type=int, default=None,
                        help="physics substep rate, a multiple of 50 (default: the endpoint's)")
    parser.add_argument("--solver-iterations", type=int, default=None,
                        help="PyBullet solver iterations per substep (default: the endpoint's)")
    parser.add_argument("--seed", type=int, default=0, help="world seed (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def stepping_motion(stand: np.ndarray, tick: int, *, period_ticks: int = 52) -> np.ndarray:
    """A walk-like load: alternate knee lifts with a hip/ankle-roll weight shift."""
    from robot_side.nao_model.body import JOINT_INDEX

    phase = 2.0 * np.pi * (tick % period_ticks) / period_ticks
    q = stand.copy()
    sway = 0.1 * np.sin(phase)
    for side in ("L", "R"):
        q[JOINT_INDEX[f"{side}HipRoll"]] += sway
        q[JOINT_INDEX[f"{side}AnkleRoll"]] -= sway
    # Positive hip roll on both legs shifts the torso over the right foot: lift the left.
    lift_l = 0.15 * max(0.0, np.sin(phase))
    lift_r = 0.15 * max(0.0, -np.sin(phase))
    for side, lift in (("L", lift_l), ("R", lift_r)):
        q[JOINT_INDEX[f"{side}HipPitch"]] -= lift
        q[JOINT_INDEX[f"{side}KneePitch"]] += 2.0 * lift
        q[JOINT_INDEX[f"{side}AnklePitch"]] -= lift
    return q


def run_bench(*, seconds: float = 20.0, uncertainty: str = "default", physics_hz: int | None = None,
              solver_iterations: int | None = None, seed: int = 0) -> dict:
    from robot_side.walk.cycle import default_cycle_path, load_cycle
    from sim_bridge.sim_endpoint import CONTROL_PERIOD_S, SimNaoEndpoint

    options: dict = {"seed": seed, "uncertainty": uncertainty}
    if physics_hz is not None:
        options["physics_hz"] = physics_hz
    if solver_iterations is not None:
        options["solver_iterations"] = solver_iterations
    cycle = load_cycle(default_cycle_path()) if default_cycle_path().exists() else None
    load = "default_cycle" if cycle is not None else "stepping_motion"
    ticks = int(round(seconds / CONTROL_PERIOD_S))
    with SimNaoEndpoint(**options) as ep:
        stand = ep.initial_joint_positions_rad
        ep.record_step_times = True
        t0 = time.perf_counter()
        for k in range(ticks):
            ep.read_sensors()
            ep.command_joints(cycle.command(k) if cycle is not None else stepping_motion(stand, k))
            ep.step_tick()
        wall_s = time.perf_counter() - t0
        truth = ep.ground_truth()
        steps = np.asarray(ep.step_times_ns, dtype=float)
        result = {
            "rtf": ticks * CONTROL_PERIOD_S / wall_s,
            "physics_hz": ep.physics_hz,
            "step_us_p50": float(np.median(steps) / 1e3),
            "step_us_p99": float(np.percentile(steps, 99) / 1e3),
            "solver_iterations": ep.solver_iterations,
            "sim_seconds": ticks * CONTROL_PERIOD_S,
            "wall_seconds": wall_s,
            "uncertainty": uncertainty,
            "load": load,
            "fell": truth.fallen,
        }
    return result


def main(args: argparse.Namespace) -> int:
    result = run_bench(seconds=args.seconds, uncertainty=args.uncertainty, physics_hz=args.physics_hz,
                       solver_iterations=args.solver_iterations, seed=args.seed)
    if args.json:
        print(json.dumps(result))
    else:
        log.info("load %s, uncertainty %s", result["load"], result["uncertainty"])
        print(f"rtf {result['rtf']:.2f}  physics {result['physics_hz']} Hz x {result['solver_iterations']} iterations  "
              f"step p50 {result['step_us_p50']:.0f} us  p99 {result['step_us_p99']:.0f} us  fell {result['fell']}")
    return 0
