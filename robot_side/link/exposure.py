"""Who can reach what mrmc listens on: this machine only, unless the user says otherwise.

Every server mrmc starts (the served web viewer and its recording server, the simulated
Nao's NAOqi services, Zenoh listeners) binds the loopback address by default. A ``--bind
HOST`` (Zenoh: a ``--listen`` endpoint or ``[zenoh] listen``) opens it wider, and the
command then says in one line what is reachable from where (:func:`reach_line`), because
none of these servers asks who connects unless the secured Zenoh link is configured.
"""

from __future__ import annotations

import argparse
import ipaddress

LOOPBACK_HOST = "127.0.0.1"
BIND_FORM = "an IP address: 127.0.0.1 (this machine only, the default), 0.0.0.0 (every interface) or an interface's own"


def check_bind_host(text: str) -> str:
    """``text`` when it is an IP address a server can bind (``127.0.0.1``, ``0.0.0.0``, ``::``,
    ``10.0.0.2``); else ValueError naming the allowed form. Host names are refused: a name may
    resolve to an address other than the one the user has in mind (``localhost`` is 127.0.0.1)."""
    if text.strip().lower() == "localhost":
        return LOOPBACK_HOST
    try:
        return str(ipaddress.ip_address(text.strip().strip("[]")))
    except ValueError:
        raise ValueError(f"--bind {text!r}: expected {BIND_FORM}") from None


def bind_host_argument(text: str) -> str:
    """argparse ``type=`` for ``--bind``: a bad address is a usage error (rc 2)."""
    try:
        return check_bind_host(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_bind_argument(parser: argparse.ArgumentParser | argparse._ArgumentGroup, *, what: str,
                      aliases: tuple[str, ...] = ()) -> None:
    """``--bind HOST`` (default loopback) for the servers ``what`` names (a plural: "... listen on")."""
    parser.add_argument("--bind", *aliases, dest="bind", metavar="HOST", type=bind_host_argument, default=LOOPBACK_HOST,
                        help=f"the address {what} listen on (default {LOOPBACK_HOST}: this machine only; "
                             "0.0.0.0: every interface, with one line saying what that exposes)")


def _address(host: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address | None:
    try:
        return ipaddress.ip_address(host.strip("[]"))
    except ValueError:
        return None  # a name: treated as reachable from elsewhere


def is_loopback(host: str) -> bool:
    """Whether a server bound to ``host`` is reachable from this machine only (``localhost`` counts)."""
    if host.strip("[]").lower() == "localhost":
        return True
    address = _address(host)
    return address is not None and address.is_loopback


def is_wildcard(host: str) -> bool:
    """Whether ``host`` means every interface (``0.0.0.0``, ``::``)."""
    address = _address(host)
    return address is not None and address.is_unspecified


def local_host(host: str) -> str:
    """The address a client on this machine uses for a server bound to ``host`` (a wildcard: loopback)."""
    if is_wildcard(host):
        return LOOPBACK_HOST if ipaddress.ip_address(host.strip("[]")).version == 4 else "::1"
    return host


def reached_from(host: str) -> str:
    """Where a server bound to ``host`` is reachable from, in words."""
    if is_loopback(host):
        return "this machine only"
    if is_wildcard(host):
        return "every machine that can reach this one"
    return f"every machine that can reach {host}"


def reach_line(what: str, host: str, *, risk: str, safely: str, at: str | None = None) -> str | None:
    """The one line a command prints when ``what`` listens beyond loopback (None on loopback).

    Args:
        what: the server(s) and port(s), e.g. "the web viewer (HTTP port 9090)".
        host: the address it is bound to.
        risk: what anyone who reaches it can do, e.g. "no authentication".
        safely: how to reach it safely instead, e.g. "use an SSH tunnel".
        at: where it listens, in the server's own words (default ``host``), e.g. a Zenoh endpoint.
    """
    if is_loopback(host):
        return None
    return f"{what} on {at or host}: reachable from {reached_from(host)}, {risk}; {safely}"
