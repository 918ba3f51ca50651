"""``mrmc robot check``: a guided first hour on a real Nao, one small step at a time.

    mrmc robot check --endpoint naoqi://HOST | lola[:///PATH] [--yes] [--dry-run]
                     [--joint LHipPitch] [--leg-stiffness 0.5] [--config FILE]

Each step is printed, then done once the person says so (``y``; ``--yes`` answers for them);
``--dry-run`` prints the steps and connects to nothing. The check stops at the first
surprise with one line of what it found, rests the robot if it can, and exits 1:

1. connect to the endpoint (entering it: the robot holds where it stands, stiffness ramps up);
2. read every sensor once and check it against the Nao's documented ranges: joint angles
   within the joint limits (``robot_side.nao_model.body``, from the Nao's URDF), stiffnesses in
   0..1, the accelerometer feeling gravity (9.81 m/s^2 +- 25 %: the robot is at rest), torso
   angles of a robot sitting or standing (under 0.35 rad), gyroscope still (under 0.5 rad/s),
   FSRs non-negative kg, battery charge a fraction in 0..1, motor temperatures plausible;
3. the fall manager's state (NAOqi: ALMotion's; LoLA: none, the bridge owns the safe
   posture) and the battery's: a charge under 20 % stops here;
4. the legs to low stiffness (``--leg-stiffness``; the robot should sit or be held);
5. one hip joint (``--joint``) moved by 2 degrees and back, measured by its encoder: it must
   travel at least half of it, and come back within 0.5 degrees;
6. the safe posture (the daemon's crouch, ``robot_side.safety.limits.safe_posture``), reached within 0.1 rad;
7. rest (the endpoint's own: NAOqi ``ALMotion.rest()``, the LoLA bridge's ramp), and the
   stiffness read back under 0.1.

While a step waits for its answer the check keeps commanding the posture it holds at 50 Hz
(under LoLA the bridge would otherwise take the silence for a dead daemon and rest the robot).
Exit codes: 0 all steps passed, 1 a surprise (the line says which), 2 bad arguments,
3 the robot could not be reached or went away.
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from robot_side.endpoints.protocol import EndpointError, SensorFrame, SteppedEndpoint
from robot_side.nao_model.body import BODY_JOINT_NAMES, JOINT_INDEX, LOWER_RAD, UPPER_RAD, clamp_to_limits
from robot_side.endpoints.naoqi.auth import EndpointRefused
from robot_side.safety.limits import CommandLimiter, safe_posture

EXIT_SURPRISE = 1
EXIT_ARGS = 2
EXIT_LOST = 3
HIP_JOINTS = ("LHipPitch", "RHipPitch", "LHipRoll", "RHipRoll", "LHipYawPitch")
LEG_JOINTS = tuple(n for n in BODY_JOINT_NAMES if any(p in n for p in ("Hip", "Knee", "Ankle")))
MOVE_DEG = 2.0
_PERIOD_S = 0.02
_MOVE_SPEED_RADPS = 0.3


@runtime_checkable
class BodyStatusSource(Protocol):
    """An endpoint that reports battery, temperatures, stiffnesses and its fall manager (None: has none)."""

    def body_status(self) -> dict[str, Any]: ...


@runtime_checkable
class StiffnessControl(Protocol):
    """An endpoint whose joint stiffnesses can be set directly."""

    def set_joint_stiffness(self, stiffness: np.ndarray) -> None: ...


class Surprise(RuntimeError):
    """What the robot said that it should not have: the check stops here."""


@dataclass(frozen=True)
class SensorRange:
    """A documented (or physical) range, and where it comes from."""

    name: str
    lo: float
    hi: float
    source: str


# What a robot at rest should read (one frame, NAOqi's units and signs).
GRAVITY_RANGE = SensorRange("accelerometer |a|", 9.80665 * 0.75, 9.80665 * 1.25, "gravity, robot at rest")
TILT_RANGE = SensorRange("torso angle", -0.35, 0.35, "a robot sitting or standing")
GYRO_RANGE = SensorRange("gyroscope", -0.5, 0.5, "a robot at rest")
FSR_RANGE = SensorRange("FSR", 0.0, 10.0, "kg per sensor; a 5.3 kg robot")
BATTERY_RANGE = SensorRange("battery charge", 0.0, 1.0, "a fraction")
TEMPERATURE_RANGE = SensorRange("motor temperature", -10.0, 70.0, "degC; warmer at rest means trouble")
STIFFNESS_RANGE = SensorRange("stiffness", 0.0, 1.0, "a fraction")
LOW_BATTERY = 0.2


def _in(values: Any, r: SensorRange, what: str, names: tuple[str, ...] | None = None) -> None:
    v = np.atleast_1d(np.asarray(values, dtype=float))
    bad = np.nonzero(~np.isfinite(v) | (v < r.lo - 1e-9) | (v > r.hi + 1e-9))[0]
    if bad.size:
        i = int(bad[0])
        label = names[i] if names is not None else f"{what}[{i}]"
        raise Surprise(f"{label} reads {v[i]:.3f}, outside {r.lo:.3g} .. {r.hi:.3g} ({r.name}: {r.source})")


def check_sensors(frame: SensorFrame, status: dict[str, Any] | None) -> list[str]:
    """Every sensor of one frame (and the body status) against its range; lines of what was read."""
    q = np.asarray(frame.joint_positions_rad, dtype=float)
    slack = 0.05
    for i, name in enumerate(BODY_JOINT_NAMES):
        if not (math.isfinite(q[i]) and LOWER_RAD[i] - slack <= q[i] <= UPPER_RAD[i] + slack):
            raise Surprise(f"{name} reads {q[i]:.3f} rad, outside its limits {LOWER_RAD[i]:.3f} .. "
                           f"{UPPER_RAD[i]:.3f} rad (the Nao's joint table)")
    g = float(np.linalg.norm(frame.accelerometer_mps2))
    _in(g, GRAVITY_RANGE, "accelerometer", ("the accelerometer's magnitude",))
    _in(frame.torso_angle_rad, TILT_RANGE, "torso angle", ("AngleX", "AngleY"))
    _in(frame.gyroscope_radps, GYRO_RANGE, "gyroscope", ("GyroscopeX", "GyroscopeY", "GyroscopeZ"))
    _in(frame.fsr_kg, FSR_RANGE, "FSR")
    lines = [f"joints within limits; |acc| {g:.2f} m/s^2; AngleX/Y {frame.torso_angle_rad[0]:+.3f}/"
             f"{frame.torso_angle_rad[1]:+.3f} rad; FSR total {float(np.sum(frame.fsr_kg)):.2f} kg"]
    if status is not None:
        _in(status["battery_charge"], BATTERY_RANGE, "battery charge", ("battery charge",))
        _in(status["temperature_c"], TEMPERATURE_RANGE, "temperature", BODY_JOINT_NAMES)
        _in(status["stiffness"], STIFFNESS_RANGE, "stiffness", BODY_JOINT_NAMES)
        t = np.asarray(status["temperature_c"], dtype=float)
        lines.append(f"battery {100 * status['battery_charge']:.0f} %; motors {t.min():.0f} .. {t.max():.0f} degC")
    return lines


class Holder:
    """Commands the held target at 50 Hz in its own thread and keeps the newest frame."""

    def __init__(self, endpoint: Any) -> None:
        self.endpoint = endpoint
        self.stepped = isinstance(endpoint, SteppedEndpoint)
        self.lock = threading.Lock()
        self.frame = endpoint.read_sensors()
        self.target = clamp_to_limits(np.asarray(self.frame.joint_positions_rad, dtype=float))
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="check-hold", daemon=True)

    def __enter__(self) -> Holder:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def _run(self) -> None:
        next_t = time.monotonic()
        try:
            while not self._stop.is_set():
                with self.lock:
                    self.endpoint.command_joints(self.target)
                    if self.stepped:
                        self.endpoint.step_tick()
                    self.frame = self.endpoint.read_sensors()
                next_t += _PERIOD_S
                time.sleep(max(0.0, next_t - time.monotonic()))
        except BaseException as exc:  # noqa: BLE001 - handed to the step that waits on it
            self.error = exc

    def latest(self) -> SensorFrame:
        if self.error is not None:
            raise self.error
        return self.frame

    def move_to(self, goal: np.ndarray, *, speed_radps: float = _MOVE_SPEED_RADPS, settle_s: float = 0.5) -> None:
        """Walk the held target to ``goal`` at ``speed_radps`` (joint and speed limits), then wait ``settle_s``."""
        limiter = CommandLimiter(max_joint_speed_radps=speed_radps, period_s=_PERIOD_S)
        goal = clamp_to_limits(np.asarray(goal, dtype=float))
        for _ in range(int(20.0 / _PERIOD_S)):
            with self.lock:
                self.target = limiter.limit(goal, self.target)
                done = np.max(np.abs(self.target - goal)) < 1e-6
            self.latest()
            if done:
                break
            time.sleep(_PERIOD_S)
        time.sleep(settle_s)
        self.latest()


@dataclass(frozen=True)
class Step:
    title: str
    run: Callable[[], list[str]] | None  # None: the connect step (done by the caller)


def _confirm(prompt: str, *, yes: bool, ask: Callable[[str], str]) -> bool:
    if yes:
        print(f"{prompt} [y/N] y (--yes)")
        return True
    return ask(f"{prompt} [y/N] ").strip().lower() in ("y", "yes")


def step_titles(url: str, joint: str, leg_stiffness: float) -> list[str]:
    return [
        f"connect to {url} (the robot holds where it stands; stiffness ramps up)",
        "read every sensor once and check it against the Nao's documented ranges",
        "the fall manager's and the battery's state",
        f"legs to low stiffness ({leg_stiffness:g}): the robot should sit or be held",
        f"move {joint} by {MOVE_DEG:g} degrees and back, measured by its encoder",
        "the safe posture (the daemon's crouch)",
        "rest (the endpoint's own), stiffness read back",
    ]


def run_check(endpoint: Any, *, url: str, joint: str = "LHipPitch", leg_stiffness: float = 0.5, yes: bool = False,
              ask: Callable[[str], str] = input) -> int:
    """The steps of the module docstring against ``endpoint`` (not yet entered); the exit code."""
    titles = step_titles(url, joint, leg_stiffness)
    n = len(titles)

    def announce(i: int) -> bool:
        print(f"[{i + 1}/{n}] {titles[i]}")
        ok = _confirm("  go?", yes=yes, ask=ask)
        if not ok:
            print(f"mrmc robot check: stopped before step {i + 1} (not confirmed)")
        return ok

    if not announce(0):
        return 0
    try:
        entered = endpoint.__enter__()
    except EndpointError as exc:
        print(f"mrmc robot check: step 1 (connect): {exc}")
        # Refused (credentials, TLS, its NAOqi version): the configuration's fault, as for mrmc robot.
        return EXIT_ARGS if isinstance(exc, EndpointRefused) else EXIT_LOST
    step = 1
    try:
        with Holder(entered) as hold:
            print("  connected")
            status_source = entered if isinstance(entered, BodyStatusSource) else None

            def sensors() -> list[str]:
                return check_sensors(hold.latest(), status_source.body_status() if status_source else None)

            def fall_and_battery() -> list[str]:
                if status_source is None:
                    return ["this endpoint reports no fall manager or battery state"]
                s = status_source.body_status()
                fm = s.get("fall_manager")
                fall = ("fall manager: none under LoLA (the bridge owns the safe posture)" if fm is None
                        else f"fall manager: {'on' if fm else 'OFF (NAOqi will not catch a fall)'}")
                if s["battery_charge"] < LOW_BATTERY:
                    raise Surprise(f"battery at {100 * s['battery_charge']:.0f} % (< {100 * LOW_BATTERY:.0f} %): "
                                   f"charge the robot first")
                return [fall, f"battery {100 * s['battery_charge']:.0f} %"]

            def legs_low() -> list[str]:
                if not isinstance(entered, StiffnessControl):
                    raise Surprise("this endpoint cannot set stiffness per joint")
                k = np.ones(len(BODY_JOINT_NAMES))
                if status_source is not None:
                    k = np.asarray(status_source.body_status()["stiffness"], dtype=float).copy()
                for name in LEG_JOINTS:
                    k[JOINT_INDEX[name]] = leg_stiffness
                with hold.lock:  # one writer of commands at a time
                    entered.set_joint_stiffness(k)
                time.sleep(0.2)
                if status_source is not None:
                    read = np.asarray(status_source.body_status()["stiffness"], dtype=float)
                    legs = read[[JOINT_INDEX[nm] for nm in LEG_JOINTS]]
                    if np.max(np.abs(legs - leg_stiffness)) > 0.05:
                        raise Surprise(f"leg stiffness reads {legs.min():.2f} .. {legs.max():.2f}, "
                                       f"commanded {leg_stiffness:g}")
                return [f"leg stiffness {leg_stiffness:g}"]

            def move_hip() -> list[str]:
                j = JOINT_INDEX[joint]
                start = hold.latest().joint_positions_rad.copy()
                delta = math.radians(MOVE_DEG)
                # Away from the nearer limit.
                sign = 1.0 if UPPER_RAD[j] - start[j] > start[j] - LOWER_RAD[j] else -1.0
                goal = hold.target.copy()
                goal[j] = start[j] + sign * delta
                hold.move_to(goal)
                moved = float(hold.latest().joint_positions_rad[j] - start[j]) * sign
                goal[j] = start[j]
                hold.move_to(goal)
                back = float(hold.latest().joint_positions_rad[j] - start[j])
                if moved < 0.5 * delta:
                    raise Surprise(f"{joint} did not move: commanded {sign * MOVE_DEG:+.1f} deg, measured "
                                   f"{sign * math.degrees(moved):+.2f} deg (motor, encoder or a blocked joint)")
                if abs(back) > math.radians(0.5):
                    raise Surprise(f"{joint} did not come back: {math.degrees(back):+.2f} deg from where it started")
                return [f"{joint}: commanded {sign * MOVE_DEG:+.1f} deg, measured "
                        f"{sign * math.degrees(moved):+.2f} deg; back within {abs(math.degrees(back)):.2f} deg"]

            def crouch() -> list[str]:
                hold.move_to(safe_posture(), speed_radps=0.5, settle_s=1.0)
                err = float(np.max(np.abs(hold.latest().joint_positions_rad - safe_posture())))
                if err > 0.1:
                    worst = BODY_JOINT_NAMES[int(np.argmax(np.abs(hold.latest().joint_positions_rad - safe_posture())))]
                    raise Surprise(f"the safe posture was not reached: {worst} is {err:.3f} rad from it")
                return [f"crouched (largest joint error {err:.3f} rad)"]

            checks = [sensors, fall_and_battery, legs_low, move_hip, crouch]
            for i, run in enumerate(checks, start=1):
                step = i + 1
                if not announce(i):
                    return 0
                for line in run():
                    print(f"  {line}")
            step = n
            if not announce(n - 1):
                return 0
        # Rest: the holder has stopped; the endpoint's own rest, at once.
        rest = getattr(entered, "rest", None)
        if rest is None:
            raise Surprise("this endpoint has no rest of its own")
        rest()
        if isinstance(entered, BodyStatusSource):
            k = np.asarray(entered.body_status()["stiffness"], dtype=float)
            if k.max() > 0.1:
                raise Surprise(f"after rest the stiffness still reads up to {k.max():.2f}")
            print(f"  rested; stiffness now at most {k.max():.2f}")
        else:
            print("  rested")
        print("mrmc robot check: all steps passed")
        return 0
    except Surprise as exc:
        print(f"mrmc robot check: step {step} ({titles[step - 1].split(' (')[0]}): {exc}")
        _rest_quietly(entered)
        return EXIT_SURPRISE
    except EndpointError as exc:
        print(f"mrmc robot check: step {step}: the robot went away: {exc}")
        return EXIT_LOST
    except Exception as exc:  # noqa: BLE001 - one line, never a traceback; the robot rested if it can be
        print(f"mrmc robot check: step {step}: unexpected {type(exc).__name__}: {exc}")
        _rest_quietly(entered)
        return EXIT_SURPRISE
    finally:
        try:
            endpoint.__exit__(None, None, None)
        except Exception as exc:  # noqa: BLE001 - report, the check's result stands
            print(f"mrmc robot check: leaving the endpoint: {exc}", file=sys.stderr)


def _rest_quietly(endpoint: Any) -> None:
    rest = getattr(endpoint, "rest", None)
    try:
        if rest is not None:
            rest()
            print("  the robot was rested")
    except Exception as exc:  # noqa: BLE001 - the surprise is what is reported
        print(f"  resting the robot failed too: {exc}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--endpoint", required=True,
                        help="the robot: naoqi://HOST, naoqis://HOST, lola[:///PATH] (or a simulator)")
    parser.add_argument("--config", help="a daemon TOML config whose [endpoint.options] apply (credentials, ports)")
    parser.add_argument("--yes", action="store_true", help="answer yes to every step (no prompts)")
    parser.add_argument("--dry-run", action="store_true", help="print the steps; connect to nothing")
    parser.add_argument("--joint", default="LHipPitch", choices=HIP_JOINTS,
                        help="the hip joint to move (default LHipPitch)")
    parser.add_argument("--leg-stiffness", type=float, default=0.5, help="the legs' low stiffness (default 0.5)")


def main(args: argparse.Namespace) -> int:
    from robot_side.config import ConfigError, load_config
    from robot_side.endpoints.table import create_endpoint

    if not 0.1 <= args.leg_stiffness <= 1.0:
        print(f"mrmc robot check: --leg-stiffness {args.leg_stiffness}: allowed range is 0.1 .. 1", file=sys.stderr)
        return EXIT_ARGS
    if args.dry_run:
        print(f"mrmc robot check --dry-run: would do, each step confirmed{' (--yes)' if args.yes else ''}:")
        titles = step_titles(args.endpoint, args.joint, args.leg_stiffness)
        for i, title in enumerate(titles, start=1):
            print(f"[{i}/{len(titles)}] {title}")
        return 0
    try:
        config = load_config(args.config, endpoint_url=args.endpoint)
        endpoint = create_endpoint(config.endpoint.url, dict(config.endpoint.options))
    except (ConfigError, ValueError) as exc:
        print(f"mrmc robot check: {exc}", file=sys.stderr)
        return EXIT_ARGS
    return run_check(endpoint, url=args.endpoint, joint=args.joint, leg_stiffness=args.leg_stiffness, yes=args.yes)
