"""``mrmc bench sim``: real-time factor of the walking simulated Nao (DIRECT, default uncertainty),
against the physics floor of the same world and with the tick's own cost split into its parts.

The load is the shipped open-loop walk cycle when it exists, otherwise an in-place stepping
motion (alternate knee lifts with a hip-roll sway, one cycle per 52 ticks as the thesis's
walk), so contacts make and break as in a walk. RTF = simulated seconds / wall seconds of
the control loop (commands, physics, sensors; world building excluded). ``step_us_p50`` is
the median wall time of one physics substep.

One run steps several copies of the same world (same seed, same physics), in turns of
``BLOCK_TICKS`` ticks so that a machine shared with other work slows them alike:

* ``control``: the walk as ``mrmc`` runs it (read sensors, command, step: the endpoint's
  sensors, servo model, motors, physics);
* ``floor``: the physics floor: the same walk's physics and nothing else: each tick the motor
  targets and caps ``control`` set (``SimNaoEndpoint.replay_motors``), then raw
  ``stepSimulation``; no sensors, no servo model, no controller. It repeats the walk bit for
  bit (``floor_repeats_walk``), so the two step the same contacts; ``rtf_vs_floor`` = the
  walk's RTF / the floor's, the share of the tick that is physics;
* ``standing``: raw ``stepSimulation`` with no control at all (the motors hold the posture the
  world settled in, so the robot stands): cheaper than walking physics (fewer contacts made
  and broken), so ``rtf_vs_standing`` mixes that in with mrmc's cost;
* ``logging``: the same with every tick also recorded to an .rrd as the daemon records it
  (``robot_side.recording.logger``, body included), its chunks sent from the tick itself so
  that the tick pays all of it (``[log] send_thread = false``);
* ``no_uncertainty``: the same walk in the ``none`` world, whose mrmc cost set against
  ``control``'s is what the uncertainty model (noise, servo model) costs a tick.

``tick_us`` splits a ``control`` tick (wall microseconds, means): ``physics`` (its substeps),
``actuation`` (command clamping, servo model, motor call), ``sensors`` (state read back, the
frame synthesised and handed out), ``load`` (the walk cycle's command and the loop itself),
``uncertainty`` (see above; part of actuation and sensors, not added again) and ``logging``
(the ``logging`` world's recorder). ``share_of_physics`` divides each by the floor's tick.
``build_ms`` is what one episode costs before its first tick (wall milliseconds, the median
over the run's worlds): ``floor`` (the carpet's heightfield: PyBullet builds its collision
shape, and its triangles for a renderer, from the heights), ``robot`` (the model loaded and
set up, the servos drawn, the spawn) and ``settle`` (half a second of physics in the initial
posture); an experiment pays it once per episode.
``--plot OUT.png`` draws the floor's tick beside the walk's, stacked by part.
The worlds are push-free (``none`` and ``default``), so the floor needs only the motors.

Physics choice (see ``sim_bridge.sim_endpoint``): 250 Hz, 20 solver iterations, a 5 cm
carpet heightfield. Measured while choosing, this load on this 2-core machine shared with
other work: 500 Hz x 20 iterations gave an RTF of 5-6.5, 500 Hz x 30 iterations with a 3 cm
carpet about 4; 10 iterations, merged fixed links or no joint-limit constraints each saved
under 10 % of a substep (~0.24 ms); 250 Hz x 20 iterations gives about 12.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import logging
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

# Ticks a world runs before the next one takes its turn (0.5 simulated seconds).
BLOCK_TICKS = 25
ENDPOINT_PARTS = ("actuation", "physics", "sensors")
BUILD_PARTS = ("floor", "robot", "settle")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds to run")
    parser.add_argument("--uncertainty", choices=("none", "default"), default="default",
                        help="uncertainty level of the simulated world (default default)")
    parser.add_argument("--physics-hz", type=int, default=None,
                        help="physics substep rate, a multiple of 50 (default: the endpoint's)")
    parser.add_argument("--solver-iterations", type=int, default=None,
                        help="PyBullet solver iterations per substep (default: the endpoint's)")
    parser.add_argument("--seed", type=int, default=0, help="world seed (default 0)")
    parser.add_argument("--plot", metavar="OUT.png", help="the floor's tick beside the walk's, by part")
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


@dataclasses.dataclass
class _World:
    """One copy of the world in the run and what its turns cost."""

    name: str
    endpoint: object
    kind: str  # "control", "replay" (of control's motor log) or "raw" (stepSimulation alone)
    logger: object = None
    tick: int = 0
    wall_ns: int = 0
    logging_ns: int = 0


class _Walk:
    """The load: the walk cycle's command of a tick, or the stepping motion."""

    def __init__(self, stand: np.ndarray) -> None:
        from robot_side.walk.cycle import default_cycle_path, load_cycle

        self.cycle = load_cycle(default_cycle_path()) if default_cycle_path().exists() else None
        self.name = "default_cycle" if self.cycle is not None else "stepping_motion"
        self.stand = stand

    def command(self, tick: int) -> np.ndarray:
        return self.cycle.command(tick) if self.cycle is not None else stepping_motion(self.stand, tick)

    def sensor_band(self, tick: int) -> tuple[np.ndarray, np.ndarray]:
        if self.cycle is None:
            return np.zeros(7), np.ones(7)
        phase = tick % self.cycle.length
        return self.cycle.sensor_mean[phase], self.cycle.sensor_std[phase]


def _record(world: _World, walk: _Walk, tick: int, frame: object, command: np.ndarray) -> None:
    """Log one tick as the daemon does: its sensors, command and joints, no correction."""
    from robot_side.link.vocabulary import model_sensor_vector
    from robot_side.recording.logger import TickFrame

    raw = model_sensor_vector(frame)
    mean, std = walk.sensor_band(tick)
    zeros = np.zeros(len(command))
    world.logger.log_frame(TickFrame(
        tick=tick, t_mono_ns=frame.t_mono_ns, period_ms=20.0, period_error_ms=0.0, tick_work_ms=0.0,
        logging_ms=0.0, walk_phase=tick % 52 if walk.cycle is None else tick % walk.cycle.length,
        sensors_raw=raw, sensors_smoothed=raw, sensor_mean=mean, sensor_std=std, model_action=command,
        command=command, measured_joints=frame.joint_positions_rad, received_values=None, scaled_values=None,
        applied_correction=np.zeros(4), joint_deltas=zeros, received=False, fresh=False, deadman=False,
        intervening=False, applied=False, fallen=False, counters=(0, 0, 0, 0, 0), sample_age_ms=None,
        fsr_kg=frame.fsr_kg))


def _turn(world: _World, walk: _Walk, ticks: int, motor_log: list) -> None:
    """Run ``ticks`` ticks of one world (a replay: what the log holds beyond it, at most
    ``ticks``), adding their wall time to its account."""
    import pybullet as p

    ep = world.endpoint
    if world.kind == "replay":
        ticks = min(ticks, len(motor_log) - world.tick)
    t0 = time.perf_counter_ns()
    if world.kind == "raw":
        cid = ep.client_id
        for _ in range(ticks * ep.substeps_per_tick):
            p.stepSimulation(physicsClientId=cid)
    elif world.kind == "replay":
        for targets, caps in motor_log[world.tick:world.tick + ticks]:
            ep.replay_motors(targets, caps)
    if world.kind != "control":
        world.wall_ns += time.perf_counter_ns() - t0
        world.tick += ticks
        return
    logging_ns = 0
    for k in range(world.tick, world.tick + ticks):
        frame = ep.read_sensors()
        command = walk.command(k)
        ep.command_joints(command)
        ep.step_tick()
        if world.logger is not None:
            s = time.perf_counter_ns()
            _record(world, walk, k, frame, command)
            logging_ns += time.perf_counter_ns() - s
    world.wall_ns += time.perf_counter_ns() - t0
    world.logging_ns += logging_ns
    world.tick += ticks


def world_options(*, seed: int = 0, physics_hz: int | None = None, solver_iterations: int | None = None) -> dict:
    """The endpoint options of every world in the run (None: the endpoint's default)."""
    options: dict = {"seed": seed}
    if physics_hz is not None:
        options["physics_hz"] = physics_hz
    if solver_iterations is not None:
        options["solver_iterations"] = solver_iterations
    return options


def run_bench(*, seconds: float = 20.0, uncertainty: str = "default", physics_hz: int | None = None,
              solver_iterations: int | None = None, seed: int = 0, show_progress: bool = False) -> dict:
    from robot_side.config import load_config
    from robot_side.nao_model.body import BODY_JOINT_NAMES
    from robot_side.nao_model.params import HAND_JOINTS
    from robot_side.recording.logger import TickLogger
    from sim_bridge.sim_endpoint import CONTROL_PERIOD_S, SimNaoEndpoint
    from tools.progress import progress

    options = world_options(seed=seed, physics_hz=physics_hz, solver_iterations=solver_iterations)
    ticks = max(1, int(round(seconds / CONTROL_PERIOD_S)))
    log_config = dataclasses.replace(load_config().log, send_thread=False)
    with tempfile.TemporaryDirectory(prefix="mrmc-bench-sim-") as tmp, contextlib.ExitStack() as stack:
        def world(name: str, *, kind: str = "control", level: str = uncertainty, logged: bool = False) -> _World:
            ep = stack.enter_context(SimNaoEndpoint(uncertainty=level, **options))
            logger = None
            if logged:
                logger = stack.enter_context(TickLogger(log_config, record_path=Path(tmp) / "bench.rrd",
                                                        recording_name="bench sim"))
            return _World(name, ep, kind, logger)

        control = world("control")
        floor = world("floor", kind="replay")
        worlds = [control, floor, world("standing", kind="raw"), world("logging", logged=True)]
        if uncertainty != "none":
            worlds.append(world("no_uncertainty", level="none"))
        control.endpoint.record_step_times = True
        motor_log: list = []
        control.endpoint.motor_log = motor_log
        walk = _Walk(control.endpoint.initial_joint_positions_rad)
        bar = progress(ticks, "bench sim") if show_progress else contextlib.nullcontext()
        with bar:
            done = 0
            while done < ticks:
                n = min(BLOCK_TICKS, ticks - done)
                # Each world takes its turn first once in a while: none always runs behind another.
                turn = done // BLOCK_TICKS
                for w in worlds[turn % len(worlds):] + worlds[:turn % len(worlds)]:
                    _turn(w, walk, n, motor_log)
                done += n
                if show_progress:
                    bar.update(n)
            _turn(floor, walk, ticks, motor_log)  # the ticks it waited for
        sim_s = ticks * CONTROL_PERIOD_S
        ep = control.endpoint
        truth = ep.ground_truth()
        steps = np.asarray(ep.step_times_ns, dtype=float)
        by_name = {w.name: w for w in worlds}

        def rtf(name: str) -> float:
            return sim_s / (by_name[name].wall_ns / 1e9)

        def mrmc_ns(w: _World) -> int:
            return w.endpoint.tick_cost_ns["actuation"] + w.endpoint.tick_cost_ns["sensors"]

        floor_us = floor.wall_ns / ticks / 1e3
        # The floor stepped the same physics: the same pose and joint angles to the last bit
        # (the hands are no joints of the model: true_joint_positions_rad gives their command).
        motors = [i for i, name in enumerate(BODY_JOINT_NAMES) if name not in HAND_JOINTS]
        repeats = (ep.torso_pose()[0].tobytes() == floor.endpoint.torso_pose()[0].tobytes()
                   and ep.true_joint_positions_rad()[motors].tobytes()
                   == floor.endpoint.true_joint_positions_rad()[motors].tobytes())
        costs = {part: ep.tick_cost_ns[part] / ticks / 1e3 for part in ENDPOINT_PARTS}
        costs["load"] = control.wall_ns / ticks / 1e3 - sum(costs.values())
        no_u = by_name.get("no_uncertainty")
        costs["uncertainty"] = 0.0 if no_u is None else (mrmc_ns(control) - mrmc_ns(no_u)) / ticks / 1e3
        costs["logging"] = by_name["logging"].logging_ns / ticks / 1e3
        overhead = ("actuation", "sensors", "load", "uncertainty", "logging")
        # What an episode costs before its first tick, each part the median over the run's worlds.
        build = {part: float(np.median([w.endpoint.build_cost_ns[part] for w in worlds])) / 1e6
                 for part in BUILD_PARTS}
        build["total"] = float(np.median([sum(w.endpoint.build_cost_ns.values()) for w in worlds])) / 1e6
        result = {
            "rtf": rtf("control"),
            "physics_floor_rtf": rtf("floor"),
            "rtf_vs_floor": rtf("control") / rtf("floor"),
            "floor_repeats_walk": repeats,
            "standing_rtf": rtf("standing"),
            "rtf_vs_standing": rtf("control") / rtf("standing"),
            "rtf_logging": rtf("logging"),
            "rtf_logging_vs_floor": rtf("logging") / rtf("floor"),
            "floor_tick_us": floor_us,
            "tick_us": costs,
            "share_of_physics": {part: costs[part] / floor_us for part in overhead},
            "build_ms": build,
            "physics_hz": ep.physics_hz,
            "step_us_p50": float(np.median(steps) / 1e3),
            "step_us_p99": float(np.percentile(steps, 99) / 1e3),
            "solver_iterations": ep.solver_iterations,
            "sim_seconds": sim_s,
            "wall_seconds": control.wall_ns / 1e9,
            "uncertainty": uncertainty,
            "load": walk.name,
            "fell": truth.fallen,
            "worlds": [w.name for w in worlds],
        }
    return result


def plot_tick(result: dict, path: str) -> None:
    """One bar for the floor's tick, one for the walk's stacked by part, one for the walk logged."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result["tick_us"]
    parts = ("physics", "actuation", "sensors", "load")
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.bar(0, result["floor_tick_us"] / 1e3, color="0.6", label="physics floor (the walk replayed)")
    for x, logged in ((1, False), (2, True)):
        bottom = 0.0
        for i, part in enumerate(parts + (("logging",) if logged else ())):
            ax.bar(x, t[part] / 1e3, bottom=bottom, color=f"C{i}", label=part if x == 2 else None)
            bottom += t[part] / 1e3
    ax.set_xticks([0, 1, 2], ["floor", f"walk\n(ratio {result['rtf_vs_floor']:.2f})",
                              f"walk, logged\n(ratio {result['rtf_logging_vs_floor']:.2f})"])
    ax.set_ylabel("wall time per 20 ms tick (ms)")
    ax.set_title(f"mrmc bench sim: {result['sim_seconds']:g} s, uncertainty {result['uncertainty']}, "
                 f"{result['physics_hz']} Hz x {result['solver_iterations']}")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(args: argparse.Namespace) -> int:
    from sim_bridge.sim_endpoint import SimNaoEndpoint

    if not (math.isfinite(args.seconds) and args.seconds > 0):
        print(f"mrmc bench sim: --seconds {args.seconds:g}: must be a positive number of simulated seconds",
              file=sys.stderr)
        return 2
    try:  # the endpoint checks its options when made, before anything is built
        SimNaoEndpoint(uncertainty=args.uncertainty, **world_options(
            seed=args.seed, physics_hz=args.physics_hz, solver_iterations=args.solver_iterations))
    except ValueError as exc:
        print(f"mrmc bench sim: {exc}", file=sys.stderr)
        return 2
    result = run_bench(seconds=args.seconds, uncertainty=args.uncertainty, physics_hz=args.physics_hz,
                       solver_iterations=args.solver_iterations, seed=args.seed, show_progress=not args.json)
    if args.plot:
        plot_tick(result, args.plot)
        result["plot"] = args.plot
    if args.json:
        print(json.dumps(result))
        return 0
    log.info("load %s, uncertainty %s", result["load"], result["uncertainty"])
    repeats = "repeats the walk" if result["floor_repeats_walk"] else "DID NOT repeat the walk"
    print(f"rtf {result['rtf']:.2f}  physics floor {result['physics_floor_rtf']:.2f} ({repeats})  "
          f"ratio {result['rtf_vs_floor']:.3f}  (logging on: rtf {result['rtf_logging']:.2f}, "
          f"ratio {result['rtf_logging_vs_floor']:.3f}; standing robot, no control: rtf {result['standing_rtf']:.2f})")
    print(f"physics {result['physics_hz']} Hz x {result['solver_iterations']} iterations  "
          f"step p50 {result['step_us_p50']:.0f} us  p99 {result['step_us_p99']:.0f} us  fell {result['fell']}")
    t, s = result["tick_us"], result["share_of_physics"]
    print(f"per tick (us): physics floor {result['floor_tick_us']:.0f}, in the walk {t['physics']:.0f}; "
          + ", ".join(f"{part} {t[part]:.0f} ({s[part]:.1%})" for part in s))
    b = result["build_ms"]
    print(f"an episode's build (ms, before its first tick): {b['total']:.0f}: "
          + ", ".join(f"{part} {b[part]:.0f}" for part in BUILD_PARTS))
    return 0
