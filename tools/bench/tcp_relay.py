"""A TCP relay that can stall a link and then deliver its backlog, for network-fault tests.

``TcpRelay(target_port)`` listens on a free loopback port and forwards every connection to
``127.0.0.1:target_port``, both directions. :meth:`TcpRelay.stall` stops delivering: it
keeps reading from both ends (so the senders are not held back, as on a link whose
buffers fill somewhere in the network) and holds the bytes; :meth:`TcpRelay.resume`
delivers the held bytes in one go and forwards live again. This is what a Wi-Fi drop-out or
a congested switch looks like to TCP: a silence, then a burst of old data.
"""

from __future__ import annotations

import logging
import socket
import threading

log = logging.getLogger(__name__)

_CHUNK = 65536


class TcpRelay:
    """See the module docstring. A context manager; ``port`` is where to connect."""

    def __init__(self, target_port: int, *, host: str = "127.0.0.1") -> None:
        self.target = (host, int(target_port))
        self._listener = socket.create_server((host, 0))
        self.port = self._listener.getsockname()[1]
        self._stalled = threading.Event()
        self._lock = threading.Lock()
        self._held: list[tuple[socket.socket, bytes]] = []
        self._sockets: list[socket.socket] = []
        self._closed = threading.Event()
        self.held_bytes = 0
        self._threads: list[threading.Thread] = []

    def __enter__(self) -> TcpRelay:
        t = threading.Thread(target=self._accept, name="relay-accept", daemon=True)
        t.start()
        self._threads.append(t)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def stall(self) -> None:
        self._stalled.set()

    def resume(self) -> int:
        """Deliver the held bytes (in order, per direction) and forward live again; returns how many."""
        total = 0
        # Under the lock: no live byte may overtake the backlog within its stream.
        with self._lock:
            for dst, data in self._held:
                try:
                    dst.sendall(data)
                    total += len(data)
                except OSError as exc:
                    log.debug("relay: delivering the backlog: %s", exc)
            self._held = []
            self._stalled.clear()
        return total

    def close(self) -> None:
        self._closed.set()
        for s in [self._listener, *self._sockets]:
            try:
                s.close()
            except OSError:
                pass

    def _accept(self) -> None:
        while not self._closed.is_set():
            try:
                client, _ = self._listener.accept()
            except OSError:
                return
            try:
                upstream = socket.create_connection(self.target, timeout=5.0)
                upstream.settimeout(None)
            except OSError as exc:
                log.debug("relay: cannot reach %s: %s", self.target, exc)
                client.close()
                continue
            for s in (client, upstream):
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._sockets += [client, upstream]
            for src, dst in ((client, upstream), (upstream, client)):
                t = threading.Thread(target=self._pump, args=(src, dst), name="relay-pump", daemon=True)
                t.start()
                self._threads.append(t)

    def _pump(self, src: socket.socket, dst: socket.socket) -> None:
        try:
            while not self._closed.is_set():
                data = src.recv(_CHUNK)
                if not data:
                    break
                with self._lock:
                    if self._stalled.is_set():
                        self._held.append((dst, data))
                        self.held_bytes += len(data)
                        continue
                    dst.sendall(data)
        except OSError:
            pass
        finally:
            for s in (src, dst):
                try:
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass
