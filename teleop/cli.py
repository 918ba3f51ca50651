"""``mrmc teleop``: stream a teacher's corrections from a device over Zenoh.

Examples::

    mrmc teleop --device gamepad --view terminal
    mrmc teleop --device wiimote --profile wiimote_nunchuk_joint
    mrmc teleop --device scripted --script balance --seconds 20 --json   # what `mrmc demo` runs

Exit codes (README "Errors and exit codes"): 0 the run ended as asked (``--seconds``, Ctrl-C,
the view's quit); 1 the device failed; 2 bad options, profile or Zenoh configuration (a key
file it names missing); 3 no session opened; and, each with one line saying why:
4 no robot state within ``--wait-robot-s``; 5 the robot refused this teacher's samples (not
the lease holder, stopped, version, space, channels, late) for longer than ``--refused-s``;
6 the robot's state arrives but never mentions this teacher's samples for that long (the link
drops them: an observer's certificate).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import threading

from robot_side.link.stop_signals import stop_on_signals
from robot_side.link.transport import Keys, ZenohConfigError
from teleop.conditioning import SIGNAL_NAMES
from teleop.devices import DEVICES, DeviceError, create_device
from teleop.devices.protocol import UsesKeys
from teleop.devices.scripted.configuration_scripted import SCRIPTS
from teleop.link_args import add_link_arguments, link_config, link_keys
from teleop.live_view import VIEWS, make_view
from teleop.profiles import (
    DEFAULT_PROFILES,
    ProfileError,
    available_profiles,
    load_profile,
)
from teleop.publisher import REFUSED_S, WAIT_ROBOT_S
from teleop.publisher import main as publish

log = logging.getLogger("teleop")

# ``PublisherStats.gave_up`` -> exit code (see the module docstring).
GIVE_UP_EXIT_CODES = {"no_robot_state": 4, "refused": 5, "not_heard": 6}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "Stream a teacher's corrections from an input device over Zenoh (thesis 4.3.1)."
    parser.add_argument("--device", choices=sorted(DEVICES), required=True, help="input device")
    parser.add_argument("--profile", metavar="NAME|FILE", default=None,
                        help=f"teacher profile; shipped: {', '.join(available_profiles())} "
                             "(default: the device's own)")
    parser.add_argument("--script", choices=SCRIPTS, default=None,
                        help="scripted device: what the teacher does (default balance)")
    parser.add_argument("--rate-hz", type=float, default=1000.0, help="samples per second (default 1000)")
    parser.add_argument("--seconds", type=float, default=None, help="stop after T seconds (default: until Ctrl-C)")
    add_link_arguments(parser)
    parser.add_argument("--sender-id", type=int, default=None, help="u32 sender id (default random per process)")
    parser.add_argument("--wait-robot-s", type=float, default=WAIT_ROBOT_S,
                        help=f"exit (code 4) when no robot state arrives within this long (default {WAIT_ROBOT_S:g}; "
                             "0: wait for ever)")
    parser.add_argument("--refused-s", type=float, default=REFUSED_S,
                        help=f"exit (code 5, 6) when the robot refuses this teacher's samples, or never hears them, "
                             f"for longer than this (default {REFUSED_S:g}; 0: never)")
    parser.add_argument("--view", choices=VIEWS, default=None,
                        help="live view (default terminal when stderr is a terminal, else none)")
    parser.add_argument("--screenshot", metavar="PNG", default=None, help="window view: save a screenshot on exit")
    parser.add_argument("--gamepad-index", type=int, default=0, help="gamepad: use the N-th joystick (default 0)")
    parser.add_argument("--cutoff-hz", type=float, default=None,
                        help="wiimote: low-pass cutoff on the accelerometers (default 5)")
    parser.add_argument("--motion-sensors", default="wiimote_nunchuk",
                        choices=("wiimote_nunchuk", "wiimote", "playstation", "switch"),
                        help="wiimote device: which evdev motion sensors (default wiimote_nunchuk)")
    parser.add_argument("--json", action="store_true", help="print the exit counters as one JSON object on stdout")


def _device_options(args: argparse.Namespace, *, keys: Keys) -> dict:
    if args.device == "scripted":
        from teleop.devices.scripted.configuration_scripted import ScriptedConfig

        return {"config": ScriptedConfig(script=args.script or "balance")}
    if args.device == "gamepad":
        from teleop.devices.gamepad.configuration_gamepad import GamepadConfig

        return {"config": GamepadConfig(index=args.gamepad_index)}
    if args.device == "wiimote":
        from teleop.devices.orientation.configuration_orientation import (
            CONTROLLER_PRESETS,
            OrientationConfig,
        )

        cfg = OrientationConfig(controllers=CONTROLLER_PRESETS[args.motion_sensors])
        if args.cutoff_hz is not None:
            from dataclasses import replace

            cfg = replace(cfg, cutoff_hz=args.cutoff_hz)
        return {"config": cfg}
    if args.device == "walk_teacher":
        from teleop.teachers.walk_teacher import WalkTeacherConfig

        # It watches the robot's ground truth where the correction stream goes.
        space = "task" if (args.profile or "").endswith("task") else "joint"
        # args.connect as given: None lets a --zenoh-config file's endpoints stand.
        return {"config": WalkTeacherConfig(space=space), "keys": keys, "connect": args.connect,
                "listen": args.listen or (), "lowlatency": args.lowlatency, "zenoh_config": args.zenoh_config,
                "mode": args.mode}
    return {}


def main(args: argparse.Namespace) -> int:
    if args.script is not None and args.device != "scripted":
        log.error("--script is only for --device scripted")
        return 2
    try:
        profile = load_profile(args.profile or DEFAULT_PROFILES[args.device])
    except ProfileError as exc:
        log.error("%s", exc)
        return 2
    if profile.device not in (args.device, "any"):
        log.warning("profile %s is written for the %s device, not %s", profile.name, profile.device, args.device)
    if not args.rate_hz > 0:
        log.error("--rate-hz must be > 0")
        return 2
    for name in ("wait_robot_s", "refused_s"):
        if not getattr(args, name) >= 0:
            print(f"mrmc teleop: --{name.replace('_', '-')} {getattr(args, name)}: must be >= 0 (0: off)",
                  file=sys.stderr)
            return 2
    try:
        conf = link_config(args)
    except ZenohConfigError as exc:
        log.error("%s", exc)
        return 2
    keys = link_keys(args)
    stop = threading.Event()
    view_kind = args.view or ("terminal" if sys.stderr.isatty() else "none")
    names = SIGNAL_NAMES[profile.space]
    full_scale = tuple(s.clamp for s in profile.signals)
    try:
        device = create_device(args.device, **_device_options(args, keys=keys))
        reserved = device.keys_in_use if isinstance(device, UsesKeys) else frozenset()
        view = make_view(view_kind, names, screenshot=args.screenshot, on_quit=stop.set, full_scale=full_scale,
                         reserved_keys=reserved)
        with stop_on_signals("teleop", stop):
            stats = publish(conf, keys, device=device, profile=profile, rate_hz=args.rate_hz,
                            seconds=args.seconds, sender_id=args.sender_id, stop=stop, view=view,
                            wait_robot_s=args.wait_robot_s or None, refused_s=args.refused_s or None)
    except ZenohConfigError as exc:
        # The session did not open (no router or daemon for a client, a refused TLS link).
        log.error("%s", exc)
        return 3
    except (DeviceError, ValueError) as exc:
        log.error("%s", exc)
        return 1
    result = {"device": args.device, "profile": profile.name, "space": profile.space.name.lower(),
              "rate_hz": args.rate_hz, "key": keys.correction, **stats.as_dict()}
    if args.json:
        print(json.dumps(result))
    else:
        print("\n".join(summary_lines(result)))
    if stats.gave_up is not None:
        print(f"mrmc teleop: {stats.gave_up_line}", file=sys.stderr)
        return GIVE_UP_EXIT_CODES[stats.gave_up]
    return 0


def summary_lines(r: dict) -> list[str]:
    """The exit counters (``--json``'s keys) as a few labelled lines a person reads."""

    def counts(d: dict) -> str:
        return ", ".join(f"{k} {v}" for k, v in d.items())

    lines = [
        f"device       {r['device']}, profile {r['profile']} ({r['space']} space) -> {r['key']} at {r['rate_hz']:g} Hz",
        f"sent         {r['sent']} samples in {r['seconds']:.1f} s (late {r['late']}, overruns {r['overruns']}, "
        f"device errors {r['device_errors']})",
        f"deadman      held {r['deadman_ticks']} ticks; device disconnected {r['disconnected_ticks']} ticks",
        f"robot        {r['states_received']} states received ({r['states_rejected']} undecodable); "
        f"says of this teacher: {r['robot_status'] or 'nothing'}; another teacher held it "
        f"{r['held_by_other_ticks']} ticks{'; STOPPED' if r['robot_stopped'] else ''}",
    ]
    if r["robot_rejections"]:
        lines.append(f"refused      {counts(r['robot_rejections'])}")
    if r["advice_sent"] or r["stops_sent"]:
        lines.append(f"sent also    {r['advice_sent']} advice operators, {r['stops_sent']} STOPs")
    if r["device_counters"]:
        lines.append(f"device says  {counts(r['device_counters'])}")
    lines += [f"warning      {w}" for w in r["link_warnings"]]
    return lines
