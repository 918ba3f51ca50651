"""NAOqi 2.9's front door for the simulated Nao: TLS, then the user and token checked, then NAOqi.

A NAOqi 2.9 robot accepts remote sessions only over TLS (``tcps://``, port 9503) and only
after libqi's authentication step: the client's first message (action 8 on service 0) carries
its capabilities, among them ``auth_user`` and ``auth_token``; the robot answers with
``__qi_auth_state`` (error or done). libqi's Python bindings (qi 3.1.5) can do the client's
side (``Session.setClientAuthenticatorFactory``) but not the server's: a Python server has no
way to set an authentication provider, and ``listenStandalone("tcps://...")`` fails ("SSL
certificates/key missing": there is no call to give it a certificate). So ``mrmc sim naoqi``
cannot require credentials by itself.

:class:`AuthGate` closes that gap in front of it: it listens with TLS (a self-signed
certificate made at start, as a robot has its own), reads the first message, checks the user
and token, and then either answers "authentication failed" and closes, or passes the
connection through, byte for byte, to the simulated NAOqi's plain ``tcp://`` port (which
answers the same first message with its own "done"). Everything a client sees is libqi's own
protocol; only the credential check is this module's.
"""

from __future__ import annotations

import datetime
import hmac
import logging
import select
import socket
import ssl
import struct
import tempfile
import threading
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

MAGIC = b"\x42\xde\xad\x42"
# id, size, version, type, flags, service, object, action (after the magic), little-endian.
HEADER = struct.Struct("<IIHBBIII")
TYPE_REPLY = 2
# libqi's authentication states as its server sends them (done is 3, measured; error 1).
AUTH_STATE_ERROR = 1
ACTION_AUTHENTICATE = 8
MAX_FIRST_MESSAGE = 65536


class GateError(ValueError):
    """A first message that is not libqi's authentication request."""


def _read_exact(sock: Any, n: int) -> bytes:
    out = b""
    while len(out) < n:
        chunk = sock.recv(n - len(out))
        if not chunk:
            raise GateError("the client closed before its first message")
        out += chunk
    return out


def _string(data: bytes, i: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", data, i)
    if n > len(data) - i - 4:
        raise GateError("a string longer than the message")
    return data[i + 4:i + 4 + n].decode("utf-8", "replace"), i + 4 + n


def _value(sig: str, data: bytes, i: int) -> tuple[Any, int]:
    # The few signatures a capability map holds (booleans, strings, integers, nested dynamics).
    if sig == "b":
        return bool(data[i]), i + 1
    if sig == "s":
        return _string(data, i)
    if sig in ("i", "I"):
        return struct.unpack_from("<i" if sig == "i" else "<I", data, i)[0], i + 4
    if sig in ("l", "L"):
        return struct.unpack_from("<q" if sig == "l" else "<Q", data, i)[0], i + 8
    if sig == "m":
        inner, i = _string(data, i)
        return _value(inner, data, i)
    raise GateError(f"capability of signature {sig!r} not understood")


def capabilities(payload: bytes) -> dict[str, Any]:
    """The map<string, dynamic> of libqi's authentication request."""
    try:
        (count,) = struct.unpack_from("<I", payload, 0)
        i, out = 4, {}
        for _ in range(min(count, 256)):
            key, i = _string(payload, i)
            sig, i = _string(payload, i)
            out[key], i = _value(sig, payload, i)
        return out
    except (struct.error, IndexError) as exc:
        raise GateError(f"a malformed capability map: {exc}") from exc


def _str(value: str) -> bytes:
    raw = value.encode()
    return struct.pack("<I", len(raw)) + raw


def refusal(message_id: int, service: int, obj: int, reason: str, state: int = AUTH_STATE_ERROR) -> bytes:
    """libqi's answer to a refused authentication: a reply whose capability map says
    ``__qi_auth_state`` error (the simulated NAOqi's "done" is ``"I"`` 3), with the reason."""
    entries = [_str("__qi_auth_state") + _str("I") + struct.pack("<I", state),
               _str("__qi_auth_err_reason") + _str("s") + _str(reason)]
    payload = struct.pack("<I", len(entries)) + b"".join(entries)
    return MAGIC + HEADER.pack(message_id, len(payload), 0, TYPE_REPLY, 0, service, obj, ACTION_AUTHENTICATE) + payload


def self_signed_context(folder: Path, host: str = "nao.local") -> ssl.SSLContext:
    """A TLS server context with a fresh self-signed certificate (as a robot's own)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, host)])
    now = datetime.datetime.now(datetime.timezone.utc)
    cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=1))
            .not_valid_after(now + datetime.timedelta(days=30)).sign(key, hashes.SHA256()))
    cert_path, key_path = folder / "robot.crt", folder / "robot.key"
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    key_path.write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                           serialization.NoEncryption()))
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    ctx.load_cert_chain(str(cert_path), str(key_path))
    return ctx


class AuthGate:
    """TLS + credentials on ``host:port`` in front of a plain NAOqi at ``backend_port``; a context manager."""

    def __init__(self, *, backend_port: int, user: str, token: str, port: int = 0, host: str = "127.0.0.1") -> None:
        if not token:
            raise ValueError("the gate needs a password or token to check against")
        self.backend_port = int(backend_port)
        self.user, self._token = str(user), str(token)
        self.host, self.port = host, int(port)
        self.accepted = 0
        self.refused = 0
        self._stop = threading.Event()
        self._listener: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._folder: tempfile.TemporaryDirectory | None = None

    @property
    def url(self) -> str:
        return f"tcps://{self.host}:{self.port}"

    def __enter__(self) -> AuthGate:
        self._folder = tempfile.TemporaryDirectory(prefix="mrmc-naoqi-tls-")
        self._ctx = self_signed_context(Path(self._folder.name))
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.bind((self.host, self.port))
        listener.listen(8)
        listener.settimeout(0.2)
        self.port = listener.getsockname()[1]
        self._listener = listener
        self._thread = threading.Thread(target=self._serve, name="naoqi-auth-gate", daemon=True)
        self._thread.start()
        log.info("NAOqi 2.9 front (TLS, user %r) on %s -> tcp://127.0.0.1:%d", self.user, self.url, self.backend_port)
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._listener is not None:
            self._listener.close()
        if self._folder is not None:
            self._folder.cleanup()

    def _serve(self) -> None:
        assert self._listener is not None
        while not self._stop.is_set():
            try:
                conn, _ = self._listener.accept()
            except (TimeoutError, OSError):
                continue
            threading.Thread(target=self._handle, args=(conn,), name="naoqi-auth-relay", daemon=True).start()

    def _handle(self, conn: socket.socket) -> None:
        try:
            conn.settimeout(5.0)
            tls = self._ctx.wrap_socket(conn, server_side=True)
        except (ssl.SSLError, OSError) as exc:
            log.info("NAOqi 2.9 front: TLS handshake failed: %s", exc)
            conn.close()
            return
        try:
            head = _read_exact(tls, 4 + HEADER.size)
            if head[:4] != MAGIC:
                raise GateError("not libqi (bad magic)")
            mid, size, _version, _type, _flags, service, obj, action = HEADER.unpack(head[4:])
            if action != ACTION_AUTHENTICATE or size > MAX_FIRST_MESSAGE:
                raise GateError(f"the first message is action {action}, not authentication")
            payload = _read_exact(tls, size)
            caps = capabilities(payload)
            user, token = str(caps.get("auth_user", "")), str(caps.get("auth_token", ""))
            ok = hmac.compare_digest(user.encode(), self.user.encode()) & \
                hmac.compare_digest(token.encode(), self._token.encode())
            if not ok:
                self.refused += 1
                log.info("NAOqi 2.9 front: refused user %r", user)
                # As libqi's own server does: the error state with its reason, then the connection closed.
                tls.sendall(refusal(mid, service, obj, "wrong user or password"))
                tls.close()
                return
            self.accepted += 1
            backend = socket.create_connection(("127.0.0.1", self.backend_port), timeout=5.0)
        except (GateError, OSError) as exc:
            log.info("NAOqi 2.9 front: %s", exc)
            tls.close()
            return
        backend.sendall(head + payload)
        _relay(tls, backend, self._stop)


def _relay(tls: ssl.SSLSocket, plain: socket.socket, stop: threading.Event) -> None:
    """Both directions in one thread: an SSL socket must not be read and written from two at once."""
    # Small messages both ways: Nagle's algorithm would hold each for a delayed ACK (tens of ms).
    for sock in (tls, plain):
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setblocking(False)
    try:
        while not stop.is_set():
            ready = [tls] if tls.pending() else select.select([tls, plain], [], [], 0.5)[0]
            for src in ready:
                try:
                    data = src.recv(65536)
                except (ssl.SSLWantReadError, BlockingIOError):
                    continue
                if not data:
                    return
                _send_all(plain if src is tls else tls, data)
    except (OSError, ssl.SSLError):
        pass
    finally:
        for sock in (tls, plain):
            try:
                sock.close()
            except OSError:
                pass


def _send_all(sock: Any, data: bytes) -> None:
    view = memoryview(data)
    while view:
        try:
            view = view[sock.send(view):]
        except (ssl.SSLWantWriteError, ssl.SSLWantReadError, BlockingIOError):
            select.select([], [sock], [], 0.5)
