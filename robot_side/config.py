"""The robot daemon's configuration: frozen dataclasses loaded from TOML and validated on load.

Every error names the file, the ``[section] key`` and what is allowed; unknown sections and
keys are errors too (a typo must not silently fall back to a default). The defaults are the
dataclasses' own, each written once, here; ``configs/default.toml`` beside this file documents
them, every key commented out at its default (``tests/robot_side/test_config.py`` keeps the two
in step). A user file may set any subset of keys.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from robot_side.endpoints.table import (
    ENDPOINTS,
    create_endpoint,
    endpoint_options,
    scheme_of,
    url_forms,
)
from robot_side.link.transport import (
    DEFAULT_PREFIX,
    DEFAULT_ROBOT,
    ZENOH_MODES,
    check_zenoh_endpoint,
)
from robot_side.link.vocabulary import CORRECTION_SPACES
from robot_side.common.validation import ConfigError, load_section, one_of, ranged, read_toml


@dataclass(frozen=True)
class LoopConfig:
    """The control loop.

    Attributes:
        rate_hz: control rate; the Nao's sensors and actuators update at 50 Hz.
        spin_s: how long before each deadline the pacer stops sleeping and spins.
        timing_window_ticks: per-tick timings kept for the summary's percentiles (a ring: the
            newest this many ticks; 30000 is 10 min at 50 Hz).
    """

    rate_hz: float = ranged(50.0, 1.0, 1000.0, "control rate, Hz")
    spin_s: float = ranged(0.0005, 0.0, 0.01, "busy-spin before each deadline, s")
    timing_window_ticks: int = ranged(30000, 10, 10_000_000, "ticks")


@dataclass(frozen=True)
class EndpointConfig:
    """Which robot to drive.

    Attributes:
        url: a scheme from ``robot_side.endpoints.table.ENDPOINTS`` ("sim", "standin"), optionally
            with "://host:port" for endpoints that take one.
        options: keyword arguments for the endpoint class (the TOML table [endpoint.options]).
    """

    url: str = "sim"
    options: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))


@dataclass(frozen=True)
class IntakeConfig:
    """The correction intake.

    Attributes:
        staleness_timeout_ms: the promise, end to end: the robot's applied correction (and its
            state broadcast) is zero within this time of the teacher's last sample. A sample
            older than this on arrival (its age from the sender's clock) is rejected as
            ``late``; one is used only while its age plus two control periods (until the next
            tick reads, and that tick's work) is within it.
        require_deadman: a correction counts only while the teacher holds the deadman.
        queue_capacity: samples buffered between two ticks (1 kHz stream -> ~20 per tick);
            the oldest are dropped beyond it, and the drop shows up as sequence gaps.
        lease_release_grace_ms: the control lease (one teacher at a time, robot_side.link.lease)
            ends when its holder has let go of the deadman this long (or its stream is stale
            past the staleness timeout); then another teacher may take it.
        max_drain_per_tick: messages decoded per tick at most (the newest); the rest are
            dropped unread and counted (``overflow``), so a flood cannot stretch a tick.
        max_senders: senders whose sequence and clock the intake tracks; the one heard from
            least recently is forgotten beyond it (counted, ``senders_evicted``).
        clock_resync_ms: a sender all of whose samples arrive late for this long has had its
            clock reset (or its link a lasting delay step): its clock offset is estimated anew.
    """

    staleness_timeout_ms: float = ranged(100.0, 1.0, 10000.0, "ms")
    require_deadman: bool = True
    queue_capacity: int = ranged(256, 1, 100000, "samples")
    lease_release_grace_ms: float = ranged(500.0, 0.0, 60000.0, "ms")
    max_drain_per_tick: int = ranged(256, 1, 100000, "messages")
    max_senders: int = ranged(16, 1, 4096, "senders")
    clock_resync_ms: float = ranged(1000.0, 10.0, 600000.0, "ms")


@dataclass(frozen=True)
class CorrectionConfig:
    """How received corrections become joint deltas.

    Attributes:
        space: "joint" (thesis 4.3.2: hip roll/pitch, ankles compensate) or "task" (4.3.3:
            feet offsets through leg FK/IK); the teacher's samples must say the same space.
        every_n_ticks: the teacher's correction is applied on every n-th tick (fig. 4.15's
            correction interval, ``timestep MOD correctioninterval = 0``), 1 <= n <= T (the walk
            cycle's length); the key was ``apply_every_m_ticks`` before (still read).
        gain: a robot-side factor on the received values (the teacher's gamma is already
            applied by teleop; keep 1.0 unless the robot needs a gentler correction).
        max_abs_rad: joint space: received values are clipped to +- this before they are applied.
        max_abs_m: task space: received feet offsets are clipped to +- this.
    """

    space: str = one_of("joint", CORRECTION_SPACES)
    every_n_ticks: int = ranged(1, 1, 100000, "ticks")
    gain: float = ranged(1.0, 0.0, 10.0, "factor")
    max_abs_rad: float = ranged(0.5, 0.0, 2.0, "rad")
    max_abs_m: float = ranged(0.05, 0.0, 0.2, "m")


@dataclass(frozen=True)
class SafetyConfig:
    """Limits between the controller and the robot.

    Attributes:
        max_joint_speed_radps: cap on any joint's commanded speed (each joint's own
            maximum from the joint table caps it further).
        fall_angle_rad: torso roll or pitch beyond this counts toward a fall.
        fall_debounce_ticks: ticks in a row beyond the angle (or with an unknown tilt)
            before the fall is declared.
        max_sensor_faults_in_row: faulty sensor frames in a row (non-finite or missing
            values) that end the run in the safe posture (exit code 4).
        max_overruns_in_row: ticks in a row more than a whole period late that end the run
            in the safe posture (exit code 6).
        estop_heartbeat_ms: 0 = off; else the robot holds its safe posture until an E-stop
            endpoint (``mrmc estop``) checks in, and stops (latched) when none has checked in
            for this long (robot_side.safety.emergency_stop).
        start_speed_radps: before the walk's first tick the robot moves to the walk's start
            posture, every joint in step, no leg joint faster than this
            (robot_side.walk.start_posture).
        start_tolerance_rad: a robot whose leg joints are all within this of the start
            posture starts walking at once.
    """

    max_joint_speed_radps: float = ranged(5.0, 0.01, 25.0, "rad/s")
    fall_angle_rad: float = ranged(0.7, 0.05, 1.57, "rad")
    fall_debounce_ticks: int = ranged(3, 1, 1000, "ticks")
    max_sensor_faults_in_row: int = ranged(5, 1, 1000, "frames")
    max_overruns_in_row: int = ranged(5, 1, 1000, "ticks")
    estop_heartbeat_ms: float = ranged(0.0, 0.0, 60000.0, "ms, 0 = off")
    start_speed_radps: float = ranged(0.5, 0.05, 5.0, "rad/s")
    start_tolerance_rad: float = ranged(0.3, 0.0, 1.0, "rad")


@dataclass(frozen=True)
class AdviceConfig:
    """Live advice operators (robot_side.walk.advice_gate): rate and cumulative bounds.

    Attributes:
        min_interval_ms: at most one advice applied per this interval.
        swing_scale_min / swing_scale_max: the product of all ScaleSwing factors stays inside.
        feet_distance_min_mm / feet_distance_max_mm: the sum of ChangeFeetDistance stays inside.
        arm_angle_min_rad / arm_angle_max_rad: the sum of ChangeArms stays inside.
    """

    min_interval_ms: float = ranged(200.0, 0.0, 60000.0, "ms")
    swing_scale_min: float = ranged(0.5, 0.0, 1.0, "factor")
    swing_scale_max: float = ranged(1.5, 1.0, 2.0, "factor")
    feet_distance_min_mm: float = ranged(-30.0, -100.0, 0.0, "mm")
    feet_distance_max_mm: float = ranged(30.0, 0.0, 100.0, "mm")
    arm_angle_min_rad: float = ranged(-0.3, -1.0, 0.0, "rad")
    arm_angle_max_rad: float = ranged(0.3, 0.0, 1.0, "rad")


@dataclass(frozen=True)
class WalkConfig:
    """The walk's model.

    Attributes:
        cycle: "default" (the shipped cycle; a synthetic standing sway if it is absent),
            "standing" (the synthetic sway), or a path to a cycle .npz (relative to the
            config file).
    """

    cycle: str = "default"


@dataclass(frozen=True)
class ZenohConfig:
    """The daemon's Zenoh session (peer, loopback by default, no multicast scouting).

    Attributes:
        prefix: key-expression prefix.
        robot: the robot's name in key expressions.
        listen: endpoints the daemon listens on (teleop connects here).
        connect: endpoints the daemon connects to.
        lowlatency: Zenoh's low-latency transport (see ``robot_side.link.transport.make_config``);
            every peer of the daemon must agree.
        mode: "peer" (teleop connects to the daemon) or "client" (through a Zenoh router
            named in ``connect``).
        config_file: a standard Zenoh JSON5 file (relative to this config file); when set it
            is the whole session configuration and mode, listen, connect and lowlatency above
            are not used (``mrmc robot --listen`` still replaces its listen endpoints).
            ``mrmc robot --zenoh-config`` overrides it; without either, ``$ZENOH_CONFIG``.
    """

    prefix: str = DEFAULT_PREFIX
    robot: str = DEFAULT_ROBOT
    listen: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
    connect: tuple[str, ...] = ()
    lowlatency: bool = True
    mode: str = one_of("peer", ZENOH_MODES)
    config_file: str = ""


@dataclass(frozen=True)
class GuardConfig:
    """The guard beside the daemon (``mrmc guard``, ``robot_side.safety.guard``).

    Attributes:
        enabled: ``mrmc robot`` starts a guard process for NAOqi endpoints (others ignore it).
        heartbeat_timeout_ms: the daemon's state broadcast missing this long puts the robot
            to rest (the endpoint's ``on_exit``: rest or stiffness off); the daemon itself
            ends (exit code 7) if its loop ever stood still this long while a guard ran.
    """

    enabled: bool = True
    heartbeat_timeout_ms: float = ranged(200.0, 40.0, 10000.0, "ms")


@dataclass(frozen=True)
class LogConfig:
    """Rerun logging.

    Attributes:
        application_id: the Rerun application id of the recording.
        flush_tick_s: the recording's batcher flushes at least this often; longer makes fewer,
            larger chunks (the .rrd footer grows with the number of chunks).
        flush_num_bytes: ... or when this many bytes are pending.
        write_footer: write the .rrd footer, a chunk manifest that makes opening a long file
            faster. Off by default: the manifest is kept in RAM for the whole session (measured
            +0.3 MB per 1000 chunks; the daemon writes ~40 chunks/s, so tens of MB per hour),
            and a killed daemon's file has none anyway. Every reader here reads files without.
        teacher_samples: also log the raw 1 kHz teacher samples.
        body: also log the Nao in 3D (URDF, joint transforms, base pose: robot_side.recording.body_log).
        batch_ticks: rows an entity buffers before it is sent as one column chunk (each send
            costs 0.1-0.5 ms whatever its size; the ~20 entities take turns, so with 25 at most
            one is sent per tick). A live viewer sees data this many periods late.
        file_flush_s: the .rrd file is flushed to the OS (``RecordingStream.flush``) at least
            this often, so a killed daemon's file holds everything logged up to about
            ``batch_ticks`` periods + ``flush_tick_s`` + this before the kill.
        send_thread: the column chunks are built and sent by a thread of their own
            (robot_side.recording.columns), so the tick pays only for appending its rows; false sends
            them from the tick itself (the same chunks, for comparison).
        min_free_disk_mb: below this much free space on the recording's disk the recording
            stops cleanly (the robot loop goes on); checked at start and every few seconds.
        warn_free_disk_mb: below this a warning is logged (once).
        allocator_purge_delay_ms: Rerun's native allocator (mimalloc) gives freed memory back to
            the system after this long (robot_side.recording.allocator); 0 keeps the daemon's resident
            memory from ratcheting up with each burst of recording work; -1 leaves mimalloc's default.
    """

    application_id: str = "mrmc"
    flush_tick_s: float = ranged(1.0, 0.01, 60.0, "s")
    flush_num_bytes: int = ranged(1 << 20, 1024, 1 << 30, "bytes")
    write_footer: bool = False
    teacher_samples: bool = True
    body: bool = True
    batch_ticks: int = ranged(25, 1, 500, "ticks")
    file_flush_s: float = ranged(0.25, 0.01, 60.0, "s")
    send_thread: bool = True
    min_free_disk_mb: float = ranged(100.0, 0.0, 1e7, "MB")
    warn_free_disk_mb: float = ranged(1000.0, 0.0, 1e7, "MB")
    allocator_purge_delay_ms: int = ranged(0, -1, 60_000, "ms")


@dataclass(frozen=True)
class DaemonConfig:
    """Everything the robot daemon is built from; ``source`` names the file(s) it came from."""

    loop: LoopConfig = LoopConfig()
    endpoint: EndpointConfig = EndpointConfig()
    intake: IntakeConfig = IntakeConfig()
    correction: CorrectionConfig = CorrectionConfig()
    safety: SafetyConfig = SafetyConfig()
    advice: AdviceConfig = AdviceConfig()
    walk: WalkConfig = WalkConfig()
    zenoh: ZenohConfig = ZenohConfig()
    log: LogConfig = LogConfig()
    guard: GuardConfig = GuardConfig()
    source: str = "<defaults>"


_SECTION_TYPES: dict[str, type] = {
    "loop": LoopConfig, "endpoint": EndpointConfig, "intake": IntakeConfig,
    "correction": CorrectionConfig, "safety": SafetyConfig, "advice": AdviceConfig, "walk": WalkConfig,
    "zenoh": ZenohConfig, "log": LogConfig, "guard": GuardConfig,
}


def default_config_path() -> Path:
    """The shipped file that documents the defaults (it sets nothing: see the module docstring)."""
    return Path(__file__).with_name("configs") / "default.toml"


# Keys renamed since: [section] -> {old key: today's key}; files with the old key keep loading.
RENAMED_KEYS: dict[str, dict[str, str]] = {"correction": {"apply_every_m_ticks": "every_n_ticks"}}


def config_from_dict(data: Mapping[str, Any], *, source: str, base: DaemonConfig | None = None) -> DaemonConfig:
    """Validate a parsed TOML document on top of ``base`` (the built-in defaults if None)."""
    config = base or DaemonConfig()
    unknown = sorted(set(data) - set(_SECTION_TYPES))
    if unknown:
        raise ConfigError(f"{source}: unknown section [{unknown[0]}]; allowed: {', '.join(_SECTION_TYPES)}")
    sections = {
        name: load_section(cls, data[name], source=source, section=name, base=getattr(config, name),
                           renamed=RENAMED_KEYS.get(name))
        for name, cls in _SECTION_TYPES.items()
        if name in data
    }
    result = dataclasses.replace(config, **sections, source=source)
    _check_cross(result)
    return result


def check_endpoint(endpoint: EndpointConfig, *, url_where: str, options_where: str) -> None:
    """The URL and options checked against the endpoint class's own parameters and checks.

    The class is imported (lazily, from ``robot_side.endpoints.table.ENDPOINTS``) and built, not
    entered: its constructor validates its arguments and opens nothing, so a typo such as
    ``stifness`` or ``mode = "dcmm"`` is a config error here rather than a traceback later.
    """
    scheme = scheme_of(endpoint.url)
    if scheme not in ENDPOINTS:
        raise ConfigError(f"{url_where} = {endpoint.url!r}: allowed values are {url_forms()}")
    if not endpoint.options and "://" not in endpoint.url:
        return  # nothing the class could refuse; do not import it (the sim imports PyBullet)
    allowed = endpoint_options(scheme)
    unknown = sorted(set(endpoint.options) - set(allowed))
    if unknown:
        elsewhere = [other for other in ENDPOINTS if other != scheme and unknown[0] in endpoint_options(other)]
        hint = f" ({unknown[0]!r} is an option of {' and '.join(elsewhere)})" if elsewhere else ""
        raise ConfigError(f"{options_where} unknown key {unknown[0]!r} for endpoint {scheme!r}{hint}; "
                          f"allowed keys: {', '.join(allowed)}")
    try:
        create_endpoint(endpoint.url)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{url_where}: {exc}") from None
    try:
        create_endpoint(endpoint.url, dict(endpoint.options))
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{options_where} {exc}") from None


def _check_cross(config: DaemonConfig) -> None:
    check_endpoint(config.endpoint, url_where=f"{config.source}: [endpoint] url",
                   options_where=f"{config.source}: [endpoint.options]")
    for key in ("listen", "connect"):
        for value in getattr(config.zenoh, key):
            try:
                check_zenoh_endpoint(value)
            except ValueError as exc:
                raise ConfigError(f"{config.source}: [zenoh] {key}: {exc}") from None
    period_ms = 1000.0 / config.loop.rate_hz
    if config.intake.staleness_timeout_ms <= 3 * period_ms:
        # Two periods are the tick quantisation of the promise (see IntakeConfig); a third leaves
        # a sample at least one period to be used in.
        raise ConfigError(
            f"{config.source}: [intake] staleness_timeout_ms = {config.intake.staleness_timeout_ms}: "
            f"must be more than three control periods ({3 * period_ms:.1f} ms at [loop] rate_hz = "
            f"{config.loop.rate_hz})"
        )
    if config.guard.heartbeat_timeout_ms <= 2 * period_ms:
        raise ConfigError(
            f"{config.source}: [guard] heartbeat_timeout_ms = {config.guard.heartbeat_timeout_ms}: "
            f"must be more than two control periods ({2 * period_ms:.1f} ms at [loop] rate_hz = "
            f"{config.loop.rate_hz})"
        )


def load_config(path: str | Path | None = None, *, endpoint_url: str | None = None) -> DaemonConfig:
    """The default config, overlaid with ``path`` if given; relative walk paths resolve against the file.

    ``endpoint_url`` (``mrmc robot --endpoint``) replaces ``[endpoint] url`` before the endpoint
    is checked. Options the file gives together with a url of another scheme belong to that
    endpoint and are dropped; options given without a url are checked against ``endpoint_url``'s.
    """
    config = DaemonConfig()
    data: dict[str, Any] = {}
    if path is not None:
        path = Path(path)
        data = read_toml(path)
    if endpoint_url is not None:
        check_endpoint(EndpointConfig(url=endpoint_url), url_where="--endpoint", options_where="--endpoint")
        table = data.get("endpoint")
        table = dict(table) if isinstance(table, dict) else {}
        if "url" in table and scheme_of(str(table["url"])) != scheme_of(endpoint_url):
            table.pop("options", None)
        data = {**data, "endpoint": {**table, "url": endpoint_url}}
    if path is None:
        return config_from_dict(data, source="--endpoint", base=config) if data else config
    config = config_from_dict(data, source=str(path), base=config)
    cycle = config.walk.cycle
    if cycle not in ("default", "standing") and not Path(cycle).is_absolute():
        config = dataclasses.replace(config, walk=WalkConfig(cycle=str((path.parent / cycle).resolve())))
    zenoh_file = config.zenoh.config_file
    if zenoh_file and not Path(zenoh_file).is_absolute():
        config = dataclasses.replace(config, zenoh=dataclasses.replace(
            config.zenoh, config_file=str((path.parent / zenoh_file).resolve())))
    if config.zenoh.config_file and not Path(config.zenoh.config_file).is_file():
        raise ConfigError(f"{path}: [zenoh] config_file = {zenoh_file!r}: no such file "
                          f"({config.zenoh.config_file}; a Zenoh JSON5 configuration, e.g. from mrmc keys init)")
    return config
