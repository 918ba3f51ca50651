"""``mrmc keys init``: a certificate authority, robot and teacher certificates, and matching
Zenoh configurations (mutual TLS; on the robot an access-control policy, default deny).

    mrmc keys init DIR --robot NAME --teacher NAME [--teacher NAME ...] [--observer NAME ...]
                   [--listen tls/HOST:PORT] [--host HOST ...] [--password]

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
from dataclasses import dataclass
from pathlib import Path

from robot_side.link.transport import DEFAULT_PREFIX, Keys

DEFAULT_LISTEN = "tls/127.0.0.1:7447"
VALID_DAYS = 825
_DECLARATIONS = ["declare_subscriber", "declare_queryable", "declare_liveliness_subscriber",
                 "liveliness_token", "liveliness_query", "query", "reply"]


@dataclass(frozen=True)
class IssuedKeys:
    """The files ``init_keys`` wrote: config path per name, and the robot's."""

    directory: Path
    robot_config: Path
    peer_configs: dict[str, Path]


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


def init_keys(directory: str | Path, *, robot: str, teachers: list[str], observers: list[str] = (),
              listen: str = DEFAULT_LISTEN, hosts: tuple[str, ...] = ("localhost", "127.0.0.1"),
              prefix: str = DEFAULT_PREFIX, password: bool = False) -> IssuedKeys:
    """Create the CA, the certificates and the Zenoh configurations in ``directory``."""
    directory = Path(directory)
    _name_ok(robot)
    names = [_name_ok(n) for n in (*teachers, *observers)]
    if not teachers:
        raise ValueError("at least one --teacher is needed")
    if len(set(names + [robot])) != len(names) + 1:
        raise ValueError("robot, teacher and observer names must all differ")
    if not listen.startswith("tls/"):
        raise ValueError(f"--listen {listen!r}: must be a tls/HOST:PORT endpoint")
    directory.mkdir(parents=True, exist_ok=True)
    if (directory / "ca.key").exists():
        raise ValueError(f"{directory}: already holds a ca.key; use an empty directory")
    ca_cert, ca_key = _make_ca(directory, robot)
    for name in (robot, *names):
        _issue(directory, name, ca_cert, ca_key, hosts)
    keys = Keys(prefix, robot)
    robot_conf = _base("peer")
    robot_conf["listen"] = {"endpoints": [listen]}
    robot_conf["connect"] = {"endpoints": []}
    robot_conf["transport"]["link"] = {"tls": _tls(directory, robot, listen=True)}
    robot_conf["access_control"] = robot_access_control(keys, teachers=list(teachers), everyone=[robot, *names])
    secrets_for: dict[str, str] = {}
    if password:
        secrets_for = {n: secrets.token_urlsafe(18) for n in names}
        dictionary = directory / "passwords.txt"
        _write_private(dictionary, "".join(f"{n}:{p}\n" for n, p in secrets_for.items()).encode())
        # Relative: mrmc reads it from the configuration's own folder (robot_side.link.transport).
        robot_conf["transport"]["auth"] = {"usrpwd": {"dictionary_file": dictionary.name}}
    robot_path = directory / "robot.json5"
    _write_private(robot_path, (json.dumps(robot_conf, indent=2) + "\n").encode())
    peers: dict[str, Path] = {}
    for name in names:
        conf = _base("peer")
        conf["listen"] = {"endpoints": []}
        conf["connect"] = {"endpoints": [listen]}
        conf["transport"]["link"] = {"tls": _tls(directory, name, listen=False)}
        if password:
            conf["transport"]["auth"] = {"usrpwd": {"user": name, "password": secrets_for[name]}}
        path = directory / f"{name}.json5"
        _write_private(path, (json.dumps(conf, indent=2) + "\n").encode())
        peers[name] = path
    return IssuedKeys(directory, robot_path, peers)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    p = parser
    p.description = "Create a CA, robot/teacher certificates and matching Zenoh TLS + access-control configs."
    p.add_argument("directory", metavar="DIR", help="an empty (or new) folder for the keys and configurations")
    p.add_argument("--robot", required=True, help="the robot's name (key expressions and its certificate)")
    p.add_argument("--teacher", action="append", required=True, metavar="NAME",
                   help="a teacher allowed to correct the robot (repeatable)")
    p.add_argument("--observer", action="append", default=[], metavar="NAME",
                   help="an authenticated peer that may read the state and STOP, never correct (repeatable)")
    p.add_argument("--listen", default=DEFAULT_LISTEN, help=f"the daemon's TLS endpoint (default {DEFAULT_LISTEN})")
    p.add_argument("--host", action="append", default=None, metavar="HOST",
                   help="a DNS name or IP the certificates are valid for (repeatable; default localhost, 127.0.0.1)")
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help=f"key expression prefix (default {DEFAULT_PREFIX})")
    p.add_argument("--password", action="store_true",
                   help="also require a user name and password on every link (zenoh usrpwd)")


def main(args: argparse.Namespace) -> int:
    try:
        issued = init_keys(args.directory, robot=args.robot, teachers=args.teacher, observers=args.observer,
                           listen=args.listen, hosts=tuple(args.host or ("localhost", "127.0.0.1")),
                           prefix=args.prefix, password=args.password)
    except (ValueError, OSError) as exc:
        print(f"mrmc keys init: {exc}", file=sys.stderr)
        return 2
    for line in start_commands(issued, teachers=args.teacher, observers=args.observer):
        print(line)
    return 0


def start_commands(issued: IssuedKeys, *, teachers: list[str], observers: list[str]) -> list[str]:
    """What each role runs with its configuration: the robot its daemon, a teacher teleop, an
    observer (whose corrections the robot never receives) only what it may do: STOP."""
    width = max(len(n) for n in ("robot", *teachers, *observers)) + 2
    lines = [f"{'robot:':<{width}} mrmc robot --zenoh-config {issued.robot_config}"]
    lines += [f"{n + ':':<{width}} mrmc teleop --zenoh-config {issued.peer_configs[n]} --device ..." for n in teachers]
    lines += [f"{n + ':':<{width}} mrmc stop --zenoh-config {issued.peer_configs[n]}   (an observer: it reads the "
              "robot state and may STOP; the robot never receives its corrections)" for n in observers]
    return lines
