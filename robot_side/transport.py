"""Zenoh sessions and key expressions, one place for both sides.

Defaults follow the measured pitfalls: peer mode on loopback only, multicast scouting and
gossip off, so nothing listens on every interface and nothing scouts the LAN.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass

import zenoh

DEFAULT_PREFIX = "mrmc"
DEFAULT_ROBOT = "nao"
DEFAULT_PORT = 7447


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


def loopback_endpoint(port: int = DEFAULT_PORT) -> str:
    return f"tcp/127.0.0.1:{port}"


def make_config(*, listen: list[str] | None = None, connect: list[str] | None = None,
                lowlatency: bool = True) -> zenoh.Config:
    """A peer configuration that only uses the endpoints it is given.

    ``lowlatency`` selects Zenoh's low-latency unicast transport (QoS off, so priorities are
    ignored; a shorter transmission path). ``mrmc bench transport`` measured it on this
    2-core machine at one-way p99 0.21-0.35 ms against 0.30-0.43 ms for the default transport
    (1 kHz, zero loss either way). Peers need not agree on it: a low-latency peer and one with
    Zenoh's default transport open a session and exchange every sample, in either role
    (tests/robot_side/test_transport_mixed.py); the measured latency gain is for two
    low-latency ends (``mrmc task`` and the teacher console always use the default).
    """
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(list(listen or [])))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect or [])))
    if lowlatency:
        conf.insert_json5("transport/unicast/lowlatency", "true")
        conf.insert_json5("transport/unicast/qos/enabled", "false")
    return conf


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


def zenoh_endpoint_argument(text: str) -> str:
    """argparse ``type=`` for ``--connect`` / ``--listen``: a bad endpoint is a usage error (rc 2)."""
    try:
        return check_zenoh_endpoint(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
