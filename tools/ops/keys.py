"""``mrmc keys init``: a certificate authority, robot and teacher certificates, and matching
Zenoh configurations (mutual TLS; on the robot an access-control policy, default deny).

    mrmc keys init DIR --robot NAME --teacher NAME [--teacher NAME ...] [--observer NAME ...]
                   [--listen tls/HOST:PORT] [--host HOST ...] [--password]
    mrmc keys init DIR --router --robot NAME [--robot NAME ...] --teacher NAME:ROBOT [...]
                   [--observer NAME ...] [--listen tls/HOST:PORT] [--host HOST ...] [--password]

What it writes into DIR (private keys mode 0600):

    ca.pem ca.key                    the certificate authority (keep ca.key off the robot)
    <robot>.pem <robot>.key          the robot daemon's certificate (CN = the robot's name)
    <name>.pem <name>.key            one per teacher and observer (CN = the name)
    robot.json5                      the daemon's Zenoh configuration: listens on TLS only,
                                     mutual TLS, access control (see below)
    <name>.json5                     each teacher's / observer's configuration: connects to
                                     the robot over TLS with its own certificate

Each .json5 embeds its certificates and private key (mode 0600), so it works wherever it is
copied, alone or with its folder; ``passwords.txt`` is named relative to ``robot.json5``.
    passwords.txt                    with --password: the robot's user:password dictionary

Access control on the daemon (zenoh ``access_control``, default deny, matched on the
certificate's common name): teachers may put on ``<prefix>/<robot>/teleop/**``; every name
this command issued (teachers, observers, the robot) may put on ``<prefix>/<robot>/safety/**``
(STOP and E-stop check-ins) and may declare subscribers, so it can read
``<prefix>/<robot>/state``; nothing else is allowed. An observer's corrections never reach the
daemon. With ``--password`` every link also needs a user name and password (zenoh ``usrpwd``),
the names being the certificate names, for labs that want a second factor; ``keys init`` without
certificates is not offered: certificates are what the policy matches.

A team through one router (``--router``): several robots, each with its own teachers
(``--teacher alice:nao1``), all of them clients of one Zenoh router that listens on ``--listen``
and holds the access control (:func:`router_access_control`). It writes ``router.json5`` (the
router's configuration: TLS only, mutual TLS, the policy; ``mrmc router --zenoh-config`` or
``zenohd -c`` opens it) and one client configuration per name: ``<robot>.json5`` for each
daemon, ``<teacher>.json5``, ``<observer>.json5``. On the router a teacher may put only on its
own robot's ``teleop/**`` and ``safety/**`` and receives only that robot's keys; a robot puts
its ``state`` and receives its own keys; an observer receives every robot's keys and may STOP
any robot, and corrects none.
"""

from __future__ import annotations

import argparse
import base64
import datetime as dt
import ipaddress
import json
import os
import secrets
import sys
from dataclasses import dataclass, field
from pathlib import Path

from robot_side.link.transport import DEFAULT_PREFIX, Keys

DEFAULT_LISTEN = "tls/127.0.0.1:7447"
VALID_DAYS = 825
_DECLARATIONS = ["declare_subscriber", "declare_queryable", "declare_liveliness_subscriber",
                 "liveliness_token", "liveliness_query", "query", "reply"]


ROUTER_NAME = "router"


@dataclass(frozen=True)
class IssuedKeys:
    """The files ``init_keys`` wrote: config path per teacher and observer, and the robot's.

    A team (``init_team_keys``): ``robot_config`` is None; ``router_config`` is the router's,
    ``robot_configs`` one per robot and ``team`` each teacher's robot."""

    directory: Path
    robot_config: Path | None
    peer_configs: dict[str, Path]
    router_config: Path | None = None
    robot_configs: dict[str, Path] = field(default_factory=dict)
    team: dict[str, str] = field(default_factory=dict)


def _name_ok(name: str) -> str:
    if not name or not all(c.isalnum() or c in "-_." for c in name):
        raise ValueError(f"name {name!r}: use letters, digits, '-', '_' or '.'")
    return name


def _write_private(path: Path, data: bytes) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)


def _sans(hosts: tuple[str, ...]):
    from cryptography import x509

    names = []
    for h in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            names.append(x509.DNSName(h))
    return x509.SubjectAlternativeName(names)


def _issue(directory: Path, name: str, ca_cert, ca_key, hosts: tuple[str, ...]) -> None:
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    key = ec.generate_private_key(ec.SECP256R1())
    now = dt.datetime.now(dt.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=VALID_DAYS))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(_sans(hosts), critical=False)
        .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                       critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    (directory / f"{name}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    _write_private(directory / f"{name}.key", key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()))


def _make_ca(directory: Path, robot: str):
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"mrmc CA for {robot}")])
    now = dt.datetime.now(dt.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(subject).issuer_name(subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=VALID_DAYS))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                     content_commitment=False, key_encipherment=False, data_encipherment=False,
                                     key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
        .sign(key, hashes.SHA256())
    )
    (directory / "ca.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    _write_private(directory / "ca.key", key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()))
    return cert, key


def _tls(directory: Path, name: str, *, listen: bool) -> dict:
    # The certificates and the private key are embedded (zenoh's *_base64 keys), not named by
    # path: zenoh opens a path relative to the working directory, so a file naming them broke
    # once copied to the teacher's machine. Embedded, each .json5 is whole on its own (and is
    # therefore as secret as the key: mode 0600).
    side = "listen" if listen else "connect"

    def embedded(file: str) -> str:
        return base64.b64encode((directory / file).read_bytes()).decode("ascii")

    return {
        "root_ca_certificate_base64": embedded("ca.pem"),
        "enable_mtls": True,
        f"{side}_private_key_base64": embedded(f"{name}.key"),
        f"{side}_certificate_base64": embedded(f"{name}.pem"),
        # Certificates name hosts (SAN); a peer reached by another address must be listed with --host.
        "verify_name_on_connect": True,
    }


def _base(mode: str) -> dict:
    # The same transport settings as mrmc's own default (robot_side.link.transport.make_config),
    # the low-latency transport, which measured the lowest latency with both ends using it.
    return {
        "mode": mode,
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {"unicast": {"lowlatency": True, "qos": {"enabled": False}}},
    }


def robot_access_control(keys: Keys, *, teachers: list[str], everyone: list[str]) -> dict:
    """The daemon's zenoh ``access_control`` table (default deny; see the module docstring)."""
    base = f"{keys.prefix}/{keys.robot}"
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            {"id": "teleop_put", "messages": ["put"], "flows": ["ingress"], "permission": "allow",
             "key_exprs": [f"{base}/teleop/**"]},
            {"id": "safety_put", "messages": ["put"], "flows": ["ingress"], "permission": "allow",
             "key_exprs": [f"{base}/safety/**"]},
            # The robot's own broadcasts leave the daemon towards subscribers.
            {"id": "robot_egress", "messages": ["put"], "flows": ["egress"], "permission": "allow",
             "key_exprs": [f"{base}/state", f"{base}/state/**"]},
            {"id": "declarations", "messages": _DECLARATIONS, "flows": ["ingress", "egress"],
             "permission": "allow", "key_exprs": ["**"]},
        ],
        "subjects": [
            {"id": "teachers", "cert_common_names": list(teachers)},
            {"id": "authenticated", "cert_common_names": list(everyone)},
        ],
        "policies": [
            {"id": "teachers_correct", "rules": ["teleop_put"], "subjects": ["teachers"]},
            {"id": "anyone_stops_and_reads", "rules": ["safety_put", "robot_egress", "declarations"],
             "subjects": ["authenticated"]},
        ],
    }


def router_access_control(prefix: str, *, team: dict[str, str], robots: list[str], observers: list[str]) -> dict:
    """The router's zenoh ``access_control`` table for a team (default deny; ``team``: each
    teacher's robot). Per robot: its teachers put on its ``teleop/**`` and ``safety/**``, it puts
    its ``state``, and both receive only its keys; observers receive every robot's keys and may
    put on any ``safety/**`` (STOP); everyone issued may declare subscribers."""
    rules: list[dict] = []
    subjects: list[dict] = []
    policies: list[dict] = []
    for robot in robots:
        base = f"{prefix}/{robot}"
        rules += [
            {"id": f"{robot}_correct", "messages": ["put"], "flows": ["ingress"], "permission": "allow",
             "key_exprs": [f"{base}/teleop/**", f"{base}/safety/**"]},
            {"id": f"{robot}_broadcast", "messages": ["put"], "flows": ["ingress"], "permission": "allow",
             "key_exprs": [f"{base}/state", f"{base}/state/**"]},
            # What the router hands on to a member of this robot's team: this robot's keys only.
            {"id": f"{robot}_receive", "messages": ["put"], "flows": ["egress"], "permission": "allow",
             "key_exprs": [f"{base}/**"]},
        ]
        subjects.append({"id": f"{robot}_robot", "cert_common_names": [robot]})
        policies.append({"id": f"{robot}_robot", "rules": [f"{robot}_broadcast", f"{robot}_receive"],
                         "subjects": [f"{robot}_robot"]})
        teachers = [t for t, r in team.items() if r == robot]
        if teachers:
            subjects.append({"id": f"{robot}_teachers", "cert_common_names": teachers})
            policies.append({"id": f"{robot}_teachers", "rules": [f"{robot}_correct", f"{robot}_receive"],
                             "subjects": [f"{robot}_teachers"]})
    rules += [
        {"id": "observe_all", "messages": ["put"], "flows": ["egress"], "permission": "allow",
         "key_exprs": [f"{prefix}/**"]},
        {"id": "stop_any", "messages": ["put"], "flows": ["ingress"], "permission": "allow",
         "key_exprs": [f"{prefix}/*/safety/**"]},
        {"id": "declarations", "messages": _DECLARATIONS, "flows": ["ingress", "egress"],
         "permission": "allow", "key_exprs": ["**"]},
    ]
    if observers:
        subjects.append({"id": "observers", "cert_common_names": list(observers)})
        policies.append({"id": "observers", "rules": ["observe_all", "stop_any"], "subjects": ["observers"]})
    subjects.append({"id": "authenticated", "cert_common_names": [*robots, *team, *observers]})
    policies.append({"id": "anyone_declares", "rules": ["declarations"], "subjects": ["authenticated"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def _check_names(robots: list[str], others: list[str], *, reserved: tuple[str, ...] = ()) -> None:
    for name in (*robots, *others):
        _name_ok(name)
    every = [*robots, *others]
    if len(set(every)) != len(every):
        raise ValueError("robot, teacher and observer names must all differ")
    for name in reserved:
        if name in every:
            raise ValueError(f"name {name!r} is taken (its files are the {name}'s)")


def _new_folder(directory: Path, listen: str) -> None:
    if not listen.startswith("tls/"):
        raise ValueError(f"--listen {listen!r}: must be a tls/HOST:PORT endpoint")
    directory.mkdir(parents=True, exist_ok=True)
    if (directory / "ca.key").exists():
        raise ValueError(f"{directory}: already holds a ca.key; use an empty directory")


def _issue_all(directory: Path, ca_name: str, names: list[str], hosts: tuple[str, ...]) -> None:
    ca_cert, ca_key = _make_ca(directory, ca_name)
    for name in names:
        _issue(directory, name, ca_cert, ca_key, hosts)


def _passwords(directory: Path, names: list[str], listener_conf: dict) -> dict[str, str]:
    """Each name's password, the listener's dictionary written beside it and named in ``listener_conf``."""
    secrets_for = {n: secrets.token_urlsafe(18) for n in names}
    dictionary = directory / "passwords.txt"
    _write_private(dictionary, "".join(f"{n}:{p}\n" for n, p in secrets_for.items()).encode())
    # Relative: mrmc reads it from the configuration's own folder (robot_side.link.transport).
    listener_conf["transport"]["auth"] = {"usrpwd": {"dictionary_file": dictionary.name}}
    return secrets_for


def _write_conf(path: Path, conf: dict) -> Path:
    _write_private(path, (json.dumps(conf, indent=2) + "\n").encode())
    return path


def _connecting(directory: Path, name: str, *, mode: str, listen: str, password: str | None) -> Path:
    """``<name>.json5``: a session of ``mode`` that connects to ``listen`` with ``name``'s certificate."""
    conf = _base(mode)
    conf["listen"] = {"endpoints": []}
    conf["connect"] = {"endpoints": [listen]}
    conf["transport"]["link"] = {"tls": _tls(directory, name, listen=False)}
    if password is not None:
        conf["transport"]["auth"] = {"usrpwd": {"user": name, "password": password}}
    return _write_conf(directory / f"{name}.json5", conf)


def init_keys(directory: str | Path, *, robot: str, teachers: list[str], observers: list[str] = (),
              listen: str = DEFAULT_LISTEN, hosts: tuple[str, ...] = ("localhost", "127.0.0.1"),
              prefix: str = DEFAULT_PREFIX, password: bool = False) -> IssuedKeys:
    """Create the CA, the certificates and the Zenoh configurations in ``directory``."""
    directory = Path(directory)
    names = [*teachers, *observers]
    _check_names([robot], names)
    if not teachers:
        raise ValueError("at least one --teacher is needed")
    _new_folder(directory, listen)
    _issue_all(directory, robot, [robot, *names], hosts)
    keys = Keys(prefix, robot)
    robot_conf = _base("peer")
    robot_conf["listen"] = {"endpoints": [listen]}
    robot_conf["connect"] = {"endpoints": []}
    robot_conf["transport"]["link"] = {"tls": _tls(directory, robot, listen=True)}
    robot_conf["access_control"] = robot_access_control(keys, teachers=list(teachers), everyone=[robot, *names])
    secrets_for = _passwords(directory, names, robot_conf) if password else {}
    robot_path = _write_conf(directory / "robot.json5", robot_conf)
    peers = {name: _connecting(directory, name, mode="peer", listen=listen, password=secrets_for.get(name))
             for name in names}
    return IssuedKeys(directory, robot_path, peers)


def init_team_keys(directory: str | Path, *, robots: list[str], team: dict[str, str], observers: list[str] = (),
                   listen: str = DEFAULT_LISTEN, hosts: tuple[str, ...] = ("localhost", "127.0.0.1"),
                   prefix: str = DEFAULT_PREFIX, password: bool = False) -> IssuedKeys:
    """A team through one router: the CA, a certificate per name (the router's too), the router's
    configuration with the access control, a client configuration per robot, teacher and observer.
    ``team``: each teacher's robot (see the module docstring)."""
    directory = Path(directory)
    if not robots:
        raise ValueError("at least one --robot is needed")
    if not team:
        raise ValueError("at least one --teacher is needed")
    for teacher, robot in team.items():
        if robot not in robots:
            raise ValueError(f"--teacher {teacher}:{robot}: no --robot {robot}")
    names = [*team, *observers]
    _check_names(list(robots), names, reserved=(ROUTER_NAME, "ca"))
    _new_folder(directory, listen)
    _issue_all(directory, f"team {', '.join(robots)}", [ROUTER_NAME, *robots, *names], hosts)
    router_conf = _base("router")
    router_conf["listen"] = {"endpoints": [listen]}
    router_conf["connect"] = {"endpoints": []}
    router_conf["transport"]["link"] = {"tls": _tls(directory, ROUTER_NAME, listen=True)}
    router_conf["access_control"] = router_access_control(prefix, team=dict(team), robots=list(robots),
                                                          observers=list(observers))
    secrets_for = _passwords(directory, [*robots, *names], router_conf) if password else {}
    router_path = _write_conf(directory / f"{ROUTER_NAME}.json5", router_conf)

    def client(name: str) -> Path:
        return _connecting(directory, name, mode="client", listen=listen, password=secrets_for.get(name))

    return IssuedKeys(directory, None, {n: client(n) for n in names}, router_config=router_path,
                      robot_configs={r: client(r) for r in robots}, team=dict(team))


def parse_team(robots: list[str], teachers: list[str]) -> dict[str, str]:
    """``--teacher NAME:ROBOT`` (or ``NAME`` where there is one robot) as {teacher: robot}."""
    team: dict[str, str] = {}
    for text in teachers:
        name, colon, robot = text.partition(":")
        if not colon:
            if len(robots) != 1:
                raise ValueError(f"--teacher {text}: name its robot ({text}:{robots[0]}), one of {', '.join(robots)}")
            robot = robots[0]
        if name in team:
            raise ValueError(f"--teacher {name}: given twice")
        team[name] = robot
    return team


def add_arguments(parser: argparse.ArgumentParser) -> None:
    p = parser
    p.description = "Create a CA, robot/teacher certificates and matching Zenoh TLS + access-control configs."
    p.add_argument("directory", metavar="DIR", help="an empty (or new) folder for the keys and configurations")
    p.add_argument("--robot", action="append", required=True, metavar="NAME",
                   help="the robot's name (key expressions and its certificate); repeatable with --router")
    p.add_argument("--teacher", action="append", required=True, metavar="NAME[:ROBOT]",
                   help="a teacher allowed to correct the robot (repeatable); with --router and several robots, "
                        "NAME:ROBOT names the one robot it may correct")
    p.add_argument("--observer", action="append", default=[], metavar="NAME",
                   help="an authenticated peer that may read the state and STOP, never correct (repeatable)")
    p.add_argument("--router", action="store_true",
                   help="a team through one Zenoh router: router.json5 (listens on --listen, holds the access "
                        "control) and a client configuration per robot, teacher and observer")
    p.add_argument("--listen", default=DEFAULT_LISTEN,
                   help=f"the daemon's (with --router: the router's) TLS endpoint (default {DEFAULT_LISTEN})")
    p.add_argument("--host", action="append", default=None, metavar="HOST",
                   help="a DNS name or IP the certificates are valid for (repeatable; default localhost, 127.0.0.1)")
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help=f"key expression prefix (default {DEFAULT_PREFIX})")
    p.add_argument("--password", action="store_true",
                   help="also require a user name and password on every link (zenoh usrpwd)")


def main(args: argparse.Namespace) -> int:
    hosts = tuple(args.host or ("localhost", "127.0.0.1"))
    try:
        if not args.router and len(args.robot) != 1:
            raise ValueError(f"--robot given {len(args.robot)} times: several robots share one router (--router)")
        team = parse_team(args.robot, args.teacher)
        if args.router:
            issued = init_team_keys(args.directory, robots=args.robot, team=team, observers=args.observer,
                                    listen=args.listen, hosts=hosts, prefix=args.prefix, password=args.password)
        else:
            for teacher, robot in team.items():
                if robot != args.robot[0]:
                    raise ValueError(f"--teacher {teacher}:{robot}: the robot here is {args.robot[0]}")
            issued = init_keys(args.directory, robot=args.robot[0], teachers=list(team), observers=args.observer,
                               listen=args.listen, hosts=hosts, prefix=args.prefix, password=args.password)
    except (ValueError, OSError) as exc:
        print(f"mrmc keys init: {exc}", file=sys.stderr)
        return 2
    for line in start_commands(issued, teachers=list(team), observers=args.observer):
        print(line)
    return 0


def start_commands(issued: IssuedKeys, *, teachers: list[str], observers: list[str]) -> list[str]:
    """What each role runs with its configuration: the robot its daemon, a teacher teleop, an
    observer (whose corrections the robot never receives) only what it may do: STOP. A team:
    the router first, each robot and teacher with its robot's name."""
    robots = list(issued.robot_configs)
    width = max(len(n) for n in ("robot", ROUTER_NAME, *robots, *teachers, *observers)) + 2
    observer_says = "(an observer: it reads the robot state and may STOP; the robot never receives its corrections)"
    if issued.router_config is None:
        lines = [f"{'robot:':<{width}} mrmc robot --zenoh-config {issued.robot_config}"]
        lines += [f"{n + ':':<{width}} mrmc teleop --zenoh-config {issued.peer_configs[n]} --device ..."
                  for n in teachers]
        lines += [f"{n + ':':<{width}} mrmc stop --zenoh-config {issued.peer_configs[n]}   {observer_says}"
                  for n in observers]
        return lines
    lines = [f"{ROUTER_NAME + ':':<{width}} mrmc router --zenoh-config {issued.router_config}   (or zenohd -c ...)"]
    lines += [f"{r + ':':<{width}} mrmc robot --robot {r} --zenoh-config {issued.robot_configs[r]} --endpoint ..."
              for r in robots]
    lines += [f"{n + ':':<{width}} mrmc teleop --robot {issued.team[n]} --zenoh-config {issued.peer_configs[n]} "
              "--device ..." for n in teachers]
    lines += [f"{n + ':':<{width}} mrmc stop --robot ROBOT --zenoh-config {issued.peer_configs[n]}   "
              "(an observer: it reads every robot's keys and may STOP any; no robot receives its corrections)"
              for n in observers]
    return lines
