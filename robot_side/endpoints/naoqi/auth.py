"""NAOqi 2.9's authenticated sessions: credentials, libqi's client authenticator, one-line errors.

A NAOqi 2.9 robot takes remote sessions only over TLS (``tcps://``, port 9503) after libqi's
authentication step, in which the client sends a user and a token (the robot's password,
or a token it issued). ``naoqis://HOST[:PORT]`` asks for that; ``naoqi://HOST[:PORT]`` is a
NAOqi 2.8 (or older) robot's plain ``tcp://`` port 9559, with no credentials.

The credentials come from the environment (``MRMC_NAOQI_USER``, ``MRMC_NAOQI_PASSWORD`` or
``MRMC_NAOQI_TOKEN``) or from the daemon config (``[endpoint.options] user``, ``password``,
``token``), never from the command line: a URL with ``user:password@`` is refused, since a
command line is visible to every user of the machine. Credentials are never sent without
TLS: ``naoqi://`` with credentials configured is refused too.

What libqi's Python bindings offer here (qi 3.1.5): ``Session.setClientAuthenticatorFactory``
with an object whose ``newAuthenticator()`` returns one with ``initialAuthData()`` (libqi sends
its ``user`` and ``token`` as the capabilities ``auth_user`` and ``auth_token``) and
``_processAuth``. libqi's TLS client does not check the robot's certificate against an
authority (a robot's is self-signed); a handshake the robot refuses is still an error.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from robot_side.endpoints.protocol import EndpointError

USER_ENV = "MRMC_NAOQI_USER"
PASSWORD_ENV = "MRMC_NAOQI_PASSWORD"
TOKEN_ENV = "MRMC_NAOQI_TOKEN"
DEFAULT_USER = "nao"


class EndpointRefused(EndpointError):
    """The robot is there but refuses this configuration (credentials, TLS, protocol version):
    a configuration error (``mrmc robot`` exits 2), not a lost robot."""


@dataclass(frozen=True)
class Credentials:
    """A user and its password or token, and where they came from (for messages; never the secret)."""

    user: str
    token: str = ""
    source: str = ""

    def __repr__(self) -> str:
        return f"Credentials(user={self.user!r}, source={self.source!r})"


def resolve_credentials(*, user: str | None = None, password: str | None = None, token: str | None = None,
                        environ: Mapping[str, str] | None = None) -> Credentials | None:
    """The configured credentials: the environment first, then the config's; None if there are none."""
    env = os.environ if environ is None else environ
    if password and token:
        raise ValueError("[endpoint.options]: set password or token, not both")
    if env.get(PASSWORD_ENV) and env.get(TOKEN_ENV):
        raise ValueError(f"set ${PASSWORD_ENV} or ${TOKEN_ENV}, not both")
    name = env.get(USER_ENV) or user or DEFAULT_USER
    for value, source in ((env.get(TOKEN_ENV), f"${TOKEN_ENV}"), (env.get(PASSWORD_ENV), f"${PASSWORD_ENV}"),
                          (token, "[endpoint.options] token"), (password, "[endpoint.options] password")):
        if value:
            return Credentials(name, value, source)
    return None


class _Authenticator:
    def __init__(self, credentials: Credentials) -> None:
        self._credentials = credentials

    def initialAuthData(self) -> dict[str, str]:  # noqa: N802 - libqi's name
        return {"user": self._credentials.user, "token": self._credentials.token}

    def _processAuth(self, data: Any) -> dict[str, str]:  # noqa: N802 - libqi's name
        return {}


class AuthenticatorFactory:
    """What ``Session.setClientAuthenticatorFactory`` takes; counts the authenticators libqi asked for."""

    def __init__(self, credentials: Credentials) -> None:
        self.credentials = credentials
        self.made = 0

    def newAuthenticator(self) -> _Authenticator:  # noqa: N802 - libqi's name
        self.made += 1
        return _Authenticator(self.credentials)


def refused_reason(message: str, *, url: str, tls: bool, credentials: Credentials | None) -> str | None:
    """The one line for a connect error that is the configuration's fault, else None."""
    low = message.lower()
    who = f"user {credentials.user!r} ({credentials.source})" if credentials else "no credentials"
    if "authentication failed" in low or "auth_err" in low:
        return f"NAOqi at {url} refused {who}: wrong password or token"
    if tls and low.strip() == "disconnected":
        # TLS was accepted and the robot hung up on the authentication step (libqi says no more).
        return f"NAOqi at {url} closed the session at the authentication step: a wrong password or token for {who}"
    if tls and "certificate" in low:
        return f"the TLS handshake with {url} failed on a certificate: {message}"
    if tls and any(s in low for s in ("stream truncated", "wrong version number", "handshake", "ssl", "tls")):
        return (f"{url} does not speak TLS: a NAOqi 2.8 (or older) robot has no authenticated port; "
                f"use naoqi://HOST (plain tcp, port 9559) without credentials ({message})")
    return None


def open_session(qi: Any, *, url: str, tls: bool, credentials: Credentials | None, timeout_ms: int) -> Any:
    """A connected ``qi.Session`` to ``url`` (tcp:// or tcps://), authenticated when ``tls``.

    Raises :class:`EndpointRefused` when the robot refuses the configuration, else
    :class:`~robot_side.endpoints.protocol.EndpointError`.
    """
    if tls and credentials is None:
        raise EndpointRefused(f"{url} is NAOqi 2.9's authenticated port: set ${PASSWORD_ENV} (or ${TOKEN_ENV}, "
                              f"and ${USER_ENV}), or [endpoint.options] password / token in the config")
    if not tls and credentials is not None:
        raise EndpointRefused(f"credentials are configured ({credentials.source}) but {url} is plain tcp: they are "
                              f"only sent over TLS; use naoqis://HOST for a NAOqi 2.9 robot")
    session = qi.Session()
    if tls:
        session.setClientAuthenticatorFactory(AuthenticatorFactory(credentials))
    try:
        session.connect(url, _async=True).value(timeout_ms)
    except RuntimeError as exc:
        session.close()
        reason = refused_reason(str(exc), url=url, tls=tls, credentials=credentials)
        if reason is not None:
            raise EndpointRefused(reason) from exc
        hint = "" if tls else " (a NAOqi 2.9 robot takes remote sessions only on naoqis://HOST, with credentials)"
        raise EndpointError(f"cannot reach NAOqi at {url}: {exc}{hint}") from exc
    return session
