"""Zenoh sessions and key expressions, one place for both sides.

Defaults follow the measured pitfalls: peer mode on loopback only, multicast scouting and
gossip off, so nothing listens on every interface and nothing scouts the LAN. A session that
listens beyond loopback (``--listen``, ``[zenoh] listen``, a configuration file) says so in
one line when it opens.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import zenoh

from robot_side.link.exposure import is_loopback, is_wildcard, reach_line

if TYPE_CHECKING:
    from robot_side.config import ZenohConfig

log = logging.getLogger(__name__)

DEFAULT_PREFIX = "mrmc"
DEFAULT_ROBOT = "nao"
DEFAULT_PORT = 7447
# Session modes mrmc builds itself: peer (a direct link to the daemon) or client (through a
# router: a peer-mode mrmc behind a router received nothing when tried here, a client did).
ZENOH_MODES = ("peer", "client")
# Zenoh's own variable for a configuration file (zenoh.Config.from_env reads the same name).
ZENOH_CONFIG_ENV = zenoh.Config.DEFAULT_CONFIG_PATH_ENV


class ZenohConfigError(ValueError):
    """A Zenoh configuration file that cannot be used; the message names the file."""


@dataclass(frozen=True)
class Keys:
    """Key expressions under ``<prefix>/<robot>/``."""

    prefix: str = DEFAULT_PREFIX
    robot: str = DEFAULT_ROBOT

    @property
    def correction(self) -> str:
        return f"{self.prefix}/{self.robot}/teleop/correction"

    @property
    def command(self) -> str:
        return f"{self.prefix}/{self.robot}/teleop/command"

    @property
    def state(self) -> str:
        return f"{self.prefix}/{self.robot}/state"

    @property
    def stop(self) -> str:
        """Emergency STOP: outside ``teleop/**`` so that any authenticated peer may send it."""
        return f"{self.prefix}/{self.robot}/safety/stop"

    @property
    def estop(self) -> str:
        """E-stop endpoint check-ins (``[safety] estop_heartbeat_ms``)."""
        return f"{self.prefix}/{self.robot}/safety/estop"


def check_robot_name(name: str) -> str:
    """``name`` when it can stand as one chunk of a key expression (``<prefix>/<robot>/...``);
    else ValueError: a '/' or a wildcard would name other robots' keys."""
    if not name or any(c in name for c in "/*$?#"):
        raise ValueError(f"robot name {name!r}: one key-expression chunk, without '/', '*', '$', '?' or '#'")
    return name


def argument_type(check: Any) -> Any:
    """argparse ``type=`` from a ``check(text) -> text`` that raises ValueError: a bad value is a
    usage error (rc 2) with the check's own words."""
    def parse(text: str) -> str:
        try:
            return check(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    parse.__name__ = check.__name__
    return parse


def loopback_endpoint(port: int = DEFAULT_PORT) -> str:
    return f"tcp/127.0.0.1:{port}"


def config_file_from(explicit: str | Path | None, configured: str | Path | None = None) -> Path | None:
    """The Zenoh configuration file to use: ``--zenoh-config``, else a configured one
    (the daemon's ``[zenoh] config_file``), else ``$ZENOH_CONFIG``, else None."""
    for candidate in (explicit, configured, os.environ.get(ZENOH_CONFIG_ENV) or None):
        if candidate:
            return Path(candidate)
    return None


# The files a Zenoh configuration names (TLS keys and certificates, the password dictionary).
# Zenoh opens them relative to the process's working directory (measured, zenoh 1.10: a TLS
# key named "alice.key" is "No such file" from any other folder), so mrmc resolves a relative
# one against the configuration file's folder: a folder of configurations and the files they
# name can be moved or copied as a whole.
_KEY_FILE_FIELDS = ("transport/link/tls/root_ca_certificate", "transport/link/tls/listen_private_key",
                    "transport/link/tls/listen_certificate", "transport/link/tls/connect_private_key",
                    "transport/link/tls/connect_certificate", "transport/auth/usrpwd/dictionary_file")


def load_config_file(path: str | Path) -> zenoh.Config:
    """A standard Zenoh JSON5 configuration, read by zenoh's own loader; a relative file name
    in it is taken relative to the file's folder, and every key file it names must exist
    (zenoh itself would only log a refused link, over and over)."""
    try:
        conf = zenoh.Config.from_file(str(path))
        folder = Path(path).resolve().parent
        for name in _KEY_FILE_FIELDS:
            value = json.loads(conf.get_json(name))
            if isinstance(value, str) and value and not Path(value).is_absolute():
                conf.insert_json5(name, json.dumps(str(folder / value)))
    except zenoh.ZError as exc:
        # zenoh appends the Rust source location; the person needs the file and the cause.
        detail = str(exc).split(" at /", 1)[0].strip()
        raise ZenohConfigError(f"{path}: not a usable Zenoh configuration ({detail})") from None
    for name in _KEY_FILE_FIELDS:
        try:
            value = json.loads(conf.get_json(name))
        except (zenoh.ZError, ValueError):
            continue
        if isinstance(value, str) and value and not Path(value).is_file():
            raise ZenohConfigError(f"{path}: {name} = {value}: no such file (key files moved or deleted? "
                                   "`mrmc keys init` makes them)")
    return conf


def make_config(*, listen: list[str] | None = None, connect: list[str] | None = None,
                lowlatency: bool = True, mode: str = "peer", config_file: str | Path | None = None) -> zenoh.Config:
    """The session configuration of every mrmc process.

    Without ``config_file``, mrmc builds it: ``mode`` (peer or client), only the endpoints it
    is given, multicast scouting and gossip off, and ``lowlatency`` selects Zenoh's low-latency
    unicast transport (QoS off, so priorities are ignored; a shorter transmission path).
    ``mrmc bench transport`` measured it on this 2-core machine at one-way p99 0.21-0.35 ms
    against 0.30-0.43 ms for the default transport (1 kHz, zero loss either way). Peers need
    not agree on it: a low-latency peer and one with Zenoh's default transport open a session
    and exchange every sample, in either role (tests/robot_side/link/test_transport_mixed.py); the
    measured latency gain is for two low-latency ends (``mrmc task`` and the teacher console
    always use the default).

    With ``config_file`` (a standard Zenoh JSON5 file), the file is the configuration: its
    mode, endpoints, scouting, transport, TLS, authentication and access control are used as
    written, and ``mode`` and ``lowlatency`` here are not applied. Only ``listen`` / ``connect``
    given explicitly (not None: the command line's ``--listen`` / ``--connect``) replace the
    file's ``listen/endpoints`` / ``connect/endpoints``.
    """
    if config_file is not None:
        conf = load_config_file(config_file)
        if listen is not None:
            conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
        if connect is not None:
            conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
        return conf
    if mode not in ZENOH_MODES:
        raise ValueError(f"zenoh mode {mode!r}: allowed values are {', '.join(ZENOH_MODES)}")
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(list(listen or [])))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect or [])))
    if lowlatency:
        conf.insert_json5("transport/unicast/lowlatency", "true")
        conf.insert_json5("transport/unicast/qos/enabled", "false")
    return conf


def command_line_config(zenoh_config: str | Path | None, *, listen: list[str] | None, connect: list[str] | None,
                        default_listen: list[str] | None = None, default_connect: list[str] | None = None,
                        lowlatency: bool = True, mode: str = "peer") -> zenoh.Config:
    """A command's session configuration: ``--zenoh-config`` (or ``$ZENOH_CONFIG``) with the
    explicit ``--listen`` / ``--connect`` (None: not given) over it, or else mrmc's own with
    the command's defaults for what was not given."""
    file = config_file_from(zenoh_config)
    if file is not None:
        return make_config(config_file=file, listen=listen, connect=connect)
    return make_config(listen=list(listen if listen is not None else default_listen or []),
                       connect=list(connect if connect is not None else default_connect or []),
                       lowlatency=lowlatency, mode=mode)


def session_config(zc: ZenohConfig, *, listen: list[str] | None = None) -> zenoh.Config:
    """The daemon's Zenoh configuration: ``[zenoh] config_file`` (or ``$ZENOH_CONFIG``) when
    set, else mrmc's own from ``[zenoh]``; ``listen`` (``mrmc robot --listen``) replaces the
    listen endpoints either way."""
    file = config_file_from(None, zc.config_file or None)
    if file is not None:
        return make_config(config_file=file, listen=listen)
    return make_config(listen=list(zc.listen if listen is None else listen), connect=list(zc.connect),
                       lowlatency=zc.lowlatency, mode=zc.mode)


def open_session(conf: zenoh.Config, *, what: str = "mrmc") -> zenoh.Session:
    """``zenoh.open`` with a one-line error (ZenohConfigError): a port already taken, a client
    that reaches no router or daemon, a TLS link the other side refuses. A session that listens
    beyond loopback says so in one line (:func:`listen_reach_line`)."""
    try:
        session = zenoh.open(conf)
    except zenoh.ZError as exc:
        message = zenoh_open_error(exc, conf)
        raise ZenohConfigError(f"{what}: {message}" if what else message) from None
    line = listen_reach_line(conf)
    if line is not None:
        log.log(logging.INFO if line.startswith(_SECURED) else logging.WARNING, "%s%s", f"{what}: " if what else "", line)
    return session


def listen_endpoints(conf: zenoh.Config) -> list[str]:
    """The endpoints a session opened with ``conf`` listens on (zenoh's per-mode default resolved:
    a file that names none listens on every interface, ``tcp/[::]:0`` for a peer)."""
    value = json.loads(conf.get_json("listen/endpoints"))
    if isinstance(value, dict):
        value = value.get(json.loads(conf.get_json("mode")) or "peer", [])
    return list(value or [])


def _endpoint_host(endpoint: str) -> str | None:
    """The host of a ``PROTOCOL/HOST:PORT`` endpoint (None: a local-only one, e.g. a Unix socket)."""
    protocol, _, address = endpoint.split("?", 1)[0].split("#", 1)[0].partition("/")
    if protocol not in _HOST_PORT_PROTOCOLS:
        return None
    return address.rpartition(":")[0].strip("[]")


_SECURED = "Zenoh (secured)"


def listen_reach_line(conf: zenoh.Config) -> str | None:
    """The one line a session listening beyond loopback prints (None when it listens on loopback only)."""
    wide = [(ep, host) for ep in listen_endpoints(conf)
            if (host := _endpoint_host(ep)) is not None and not is_loopback(host)]
    if not wide:
        return None
    hosts = [host for _, host in wide]
    host = next((h for h in hosts if is_wildcard(h)), hosts[0])
    names = ", ".join(ep for ep, _ in wide)
    mtls = json.loads(conf.get_json("transport/link/tls/enable_mtls") or "null") is True
    if mtls and all(ep.startswith("tls/") for ep, _ in wide):
        return reach_line(_SECURED, host, at=names,
                          risk="but only peers holding a certificate of its CA open a link (mutual TLS)",
                          safely="what each may do is its access-control policy")
    return reach_line("Zenoh", host, at=names,
                      risk="with no authentication (anyone there can correct the robot, or STOP it)",
                      safely="use the secured link instead (mrmc keys init, --zenoh-config), or an SSH tunnel")


def has_link(session: zenoh.Session) -> bool:
    """Whether the session reached anyone (a peer or a router): a peer-mode session opens even
    when nothing answers at its connect endpoints."""
    return bool(list(session.info.peers_zid()) or list(session.info.routers_zid()))


def zenoh_open_error(exc: Exception, conf: zenoh.Config | None = None) -> str:
    """zenoh's error on opening a session, in one line without its Rust source paths."""
    detail = str(exc).split(" at /", 1)[0].strip()
    if "Address already in use" in detail:
        listen = ", ".join(listen_endpoints(conf)) if conf is not None else "its endpoint"
        return (f"cannot listen on {listen}: the address is already in use (is another mrmc robot "
                f"running? choose another with --listen tcp/127.0.0.1:PORT)")
    unreachable = re.match(r"Unable to connect to any of \[(.*)\]!?$", detail)
    if unreachable:
        # zenoh names the endpoints as Rust values ("Single(tcp/127.0.0.1:7447)"): their text is enough.
        endpoints = ", ".join(re.findall(r"\w+/[^\s,()\]]+", unreachable.group(1))) or unreachable.group(1)
        return f"cannot open the Zenoh session: nothing answers on {endpoints} (is the robot daemon or router running?)"
    return f"cannot open the Zenoh session: {detail}"


def add_zenoh_config_argument(parser: Any, *, overrides: str | None = None) -> None:
    """``--zenoh-config FILE`` for every mrmc command that opens a session."""
    parser.add_argument(
        "--zenoh-config", metavar="FILE", default=None,
        help="a standard Zenoh JSON5 configuration (TLS, access control, client mode, routers); it replaces "
             f"mrmc's own session settings{', overrides ' + overrides if overrides else ''} "
             f"(default: ${ZENOH_CONFIG_ENV} if set)")


def add_session_arguments(parser: Any, *, listens: bool, overrides: str | None = None,
                          connect_help: str | None = None) -> None:
    """The one set of Zenoh options of every mrmc command that joins a robot's link:
    ``--robot``, ``--prefix``, ``--connect`` / ``--listen`` (repeatable, checked endpoints) and
    ``--zenoh-config``. ``listens``: the command listens on loopback port DEFAULT_PORT by
    default (a task robot); otherwise it connects there (a teacher, the console)."""
    loopback = loopback_endpoint(DEFAULT_PORT)
    parser.add_argument("--robot", default=DEFAULT_ROBOT, type=robot_name_argument,
                        help=f"robot name in the key expressions (default {DEFAULT_ROBOT})")
    parser.add_argument("--prefix", default=DEFAULT_PREFIX, help=f"key expression prefix (default {DEFAULT_PREFIX})")
    parser.add_argument("--connect", action="append", default=None, metavar="ENDPOINT", type=zenoh_endpoint_argument,
                        help=connect_help or ("Zenoh endpoint to connect to (repeatable; default none)" if listens else
                                              f"Zenoh endpoint to connect to (repeatable; default {loopback}, "
                                              "where the robot listens; none with --listen)"))
    parser.add_argument("--listen", action="append", default=None, metavar="ENDPOINT", type=zenoh_endpoint_argument,
                        help=(f"Zenoh endpoint to listen on (repeatable; default {loopback}; none with --connect)"
                              if listens else "Zenoh endpoint to listen on (repeatable; default none)"))
    add_zenoh_config_argument(parser, overrides=overrides)


def session_keys(args: Any) -> Keys:
    """The key expressions ``--prefix`` and ``--robot`` name."""
    return Keys(prefix=args.prefix, robot=args.robot)


def session_endpoints(args: Any, *, listens: bool) -> tuple[list[str], list[str]]:
    """(listen, connect) of :func:`add_session_arguments`'s options with the command's default:
    the loopback port when neither is given, listened on (``listens``) or connected to."""
    listen, connect = list(args.listen or []), list(args.connect or [])
    if args.listen is None and args.connect is None:
        (listen if listens else connect).append(loopback_endpoint(DEFAULT_PORT))
    return listen, connect


def declare_correction_publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """The teacher stream's publisher QoS, in one place for teleop and the benchmark.

    Express (no batching) with congestion control BLOCK: batching adds latency at 1 kHz,
    and DROP was measured to lose up to 0.5 % of the stream under CPU load here. The
    REAL_TIME priority only counts on a session with QoS on (``make_config(lowlatency=False)``).
    """
    return session.declare_publisher(
        key,
        express=True,
        congestion_control=zenoh.CongestionControl.BLOCK,
        priority=zenoh.Priority.REAL_TIME,
    )


# Protocols whose address is HOST:PORT, and others whose address is a path or a device.
_HOST_PORT_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
_OTHER_PROTOCOLS = ("unixsock-stream", "unixpipe", "serial", "vsock")
ENDPOINT_FORM = "PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447"


def check_zenoh_endpoint(text: str) -> str:
    """``text`` when it is a Zenoh endpoint (``tcp/127.0.0.1:7447``); else ValueError with the form.

    Zenoh's own parser accepts ``tcp/127.0.0.1`` (no port) and ``foo/bar`` and fails only
    when the session opens, with a Rust source path; this says what is wrong before anything starts.
    """
    address_part = text.split("?", 1)[0].split("#", 1)[0]
    protocol, slash, address = address_part.partition("/")
    if not slash:
        hint = f" (did you mean tcp/{text}?)" if ":" in text else ""
        raise ValueError(f"{text!r} is not a Zenoh endpoint: expected {ENDPOINT_FORM}{hint}")
    if protocol in _OTHER_PROTOCOLS:
        if not address:
            raise ValueError(f"{text!r}: {protocol} needs an address after '{protocol}/'")
        return text
    if protocol not in _HOST_PORT_PROTOCOLS:
        raise ValueError(f"{text!r}: unknown Zenoh protocol {protocol!r}; expected {ENDPOINT_FORM} "
                         f"(protocols: {', '.join(_HOST_PORT_PROTOCOLS + _OTHER_PROTOCOLS)})")
    host, colon, port = address.rpartition(":")
    if not colon or not host or host == "[]":
        raise ValueError(f"{text!r} has no {'port' if address and not colon else 'host'}: expected {ENDPOINT_FORM}")
    if not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"{text!r}: port {port!r} is not a number in 0..65535; expected {ENDPOINT_FORM}")
    return text


# argparse ``type=`` for ``--connect`` / ``--listen`` and for ``--robot``.
zenoh_endpoint_argument = argument_type(check_zenoh_endpoint)
robot_name_argument = argument_type(check_robot_name)
