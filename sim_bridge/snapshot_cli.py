"""``mrmc sim snapshot OUT.png``: render the simulated Nao to a PNG (software renderer, headless).

``--controller stand`` holds the initial crouch; ``--controller openloop`` plays the shipped
walk cycle (``robot_side/walk/default_cycle.npz``, or ``--cycle FILE``) tick by tick for
``--at-seconds`` before the picture is taken.
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path

import numpy as np
import pybullet as p

from robot_side.walk.cycle import cycle_path_argument

log = logging.getLogger(__name__)

CONTROLLERS = ("stand", "openloop")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("out", type=Path, help="PNG file to write")
    parser.add_argument("--controller", choices=CONTROLLERS, default="stand",
                        help="stand: hold the initial posture; openloop: play the walk cycle (default stand)")
    parser.add_argument("--at-seconds", type=float, default=0.0, help="simulated time before the picture")
    parser.add_argument("--cycle", type=cycle_path_argument, default=None, metavar="FILE|default",
                        help="walk cycle file (openloop; default: the shipped one)")
    parser.add_argument("--uncertainty", choices=("none", "default", "servo", "pushes"), default="none",
                        help="uncertainty level of the simulated world (default none)")
    parser.add_argument("--seed", type=int, default=0, help="world seed (default 0)")
    parser.add_argument("--width", type=int, default=800, help="image width, pixels (default 800)")
    parser.add_argument("--height", type=int, default=600, help="image height, pixels (default 600)")
    parser.add_argument("--yaw-deg", type=float, default=50.0, help="camera yaw around the robot")
    parser.add_argument("--distance-m", type=float, default=1.1, help="camera distance from the torso, m (default 1.1)")


def render(endpoint, *, width: int = 800, height: int = 600, yaw_deg: float = 50.0,
           pitch_deg: float = -15.0, distance_m: float = 1.1) -> np.ndarray:
    """An RGB (height, width, 3) uint8 image of ``endpoint``'s robot, camera aimed at its torso."""
    cid = endpoint.client_id
    torso, _ = endpoint.torso_pose()
    target = [float(torso[0]), float(torso[1]), 0.22]
    view = p.computeViewMatrixFromYawPitchRoll(target, distance_m, yaw_deg, pitch_deg, 0.0, 2,
                                               physicsClientId=cid)
    proj = p.computeProjectionMatrixFOV(fov=45.0, aspect=width / height, nearVal=0.05, farVal=30.0,
                                        physicsClientId=cid)
    light = [math.cos(math.radians(yaw_deg + 30)) * 2.0, math.sin(math.radians(yaw_deg + 30)) * 2.0, 3.0]
    _, _, rgba, _, _ = p.getCameraImage(width, height, view, proj, lightDirection=light, shadow=1,
                                        renderer=p.ER_TINY_RENDERER, physicsClientId=cid)
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]


def write_png(path: Path, rgb: np.ndarray) -> None:
    import matplotlib.image

    path.parent.mkdir(parents=True, exist_ok=True)
    matplotlib.image.imsave(str(path), rgb)


def main(args: argparse.Namespace) -> int:
    from robot_side.walk.cycle import default_cycle_path, load_cycle
    from sim_bridge.sim_endpoint import CONTROL_PERIOD_S, SimNaoEndpoint

    cycle = None
    if args.controller == "openloop":
        cycle_path = args.cycle if args.cycle is not None else default_cycle_path()
        if not Path(cycle_path).exists():
            log.error("no walk cycle at %s: make one with `mrmc walk capture` (or pass --cycle FILE)", cycle_path)
            return 2
        cycle = load_cycle(cycle_path)
    if args.at_seconds < 0:
        log.error("--at-seconds must be >= 0")
        return 2
    ticks = int(round(args.at_seconds / CONTROL_PERIOD_S))
    with SimNaoEndpoint(seed=args.seed, uncertainty=args.uncertainty, stripes=True) as ep:
        stand = ep.initial_joint_positions_rad
        for k in range(ticks):
            ep.command_joints(cycle.command(k) if cycle is not None else stand)
            ep.step_tick()
        truth = ep.ground_truth()
        rgb = render(ep, width=args.width, height=args.height, yaw_deg=args.yaw_deg, distance_m=args.distance_m)
    write_png(args.out, rgb)
    log.info("wrote %s at t=%.2f s (controller %s): torso at %s, fallen=%s, walked %.2f m", args.out,
             ticks * CONTROL_PERIOD_S, args.controller, np.round(truth.base_position_m, 3), truth.fallen,
             truth.distance_walked_m)
    return 0
