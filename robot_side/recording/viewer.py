"""Where a recording is watched live: a spawned viewer, a viewer at a URL, a served web viewer.

Every command that logs to Rerun takes the same three options (:func:`add_viewer_arguments`):

- ``--spawn``: start a native viewer on this machine (``rerun``, shipped with rerun-sdk) and
  stream the recording to it. Without a display there is nothing to show it on: one warning
  line, and the run goes on without that sink (no connection attempts, no delay).
- ``--rerun-url URL``: stream to a viewer that is already running, e.g. ``rerun`` on the
  teacher's laptop (``rerun+http://HOST:9876/proxy``). Not ``--connect``: in ``mrmc teleop``
  that word is a Zenoh endpoint.
- ``--serve-web``: host the recording on a gRPC server here and Rerun's web viewer over
  HTTP, for a browser that opens ``http://HOST:WEB_PORT/?url=...`` (from another machine,
  through an SSH tunnel: neither asks who connects, and the gRPC server also accepts data).

Every server these options start binds 127.0.0.1 by default: the web viewer and its gRPC
server follow ``--bind``; a spawned viewer is this machine's window and always listens on
loopback. Rerun's in-process web server always binds every interface, so the web viewer is
served by a ``rerun --serve-web --bind HOST`` child process (:class:`WebViewerProcess`),
which ends with this one.

The sinks are added to the session's own ``RecordingStream`` (never Rerun's global one,
which the daemon leaves disabled).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robot_side.link.exposure import LOOPBACK_HOST, add_bind_argument, check_bind_host, is_wildcard, local_host, reach_line

log = logging.getLogger(__name__)

DEFAULT_VIEWER_PORT = 9876   # rerun's own default for a spawned viewer and a gRPC server
DEFAULT_WEB_PORT = 9090      # rerun's default web viewer port
URL_SCHEMES = ("rerun+http://", "rerun+https://", "rerun://")
_WEB_VIEWER_START_S = 15.0   # it listened after 0.2 s on an idle machine here; the margin is for a loaded one


class ViewerOptionError(ValueError):
    """A viewer option that cannot work (bad URL, bad port)."""


@dataclass(frozen=True)
class ViewerOptions:
    """How a session is watched live besides its .rrd file.

    Attributes:
        spawn: start a native viewer here (skipped, with one warning, without a display).
        url: stream to the viewer at this gRPC URL (``rerun+http://HOST:PORT/proxy``).
        serve_web: serve the recording (gRPC on ``grpc_port``) and the web viewer (``web_port``).
        spawn_port: the port of the spawned viewer (an already running viewer there is reused).
        grpc_port: the gRPC server's port with ``serve_web``.
        web_port: the web viewer's HTTP port with ``serve_web``.
        bind: the address the web viewer and the gRPC server listen on with ``serve_web``
            (default loopback: this machine only).
    """

    spawn: bool = False
    url: str | None = None
    serve_web: bool = False
    spawn_port: int = DEFAULT_VIEWER_PORT
    grpc_port: int = DEFAULT_VIEWER_PORT
    web_port: int = DEFAULT_WEB_PORT
    bind: str = LOOPBACK_HOST

    def __post_init__(self) -> None:
        if self.url is not None and not self.url.startswith(URL_SCHEMES):
            raise ViewerOptionError(
                f"--rerun-url {self.url!r}: expected a Rerun viewer URL such as rerun+http://HOST:9876/proxy")
        for name in ("spawn_port", "grpc_port", "web_port"):
            port = getattr(self, name)
            if not 1 <= int(port) <= 65535:
                raise ViewerOptionError(f"{name} {port}: allowed range is 1 .. 65535")
        if self.spawn and self.serve_web and self.spawn_port == self.grpc_port:
            raise ViewerOptionError(f"--spawn and --serve-web both want port {self.grpc_port}: give --grpc-port")
        if self.serve_web and self.grpc_port == self.web_port:
            raise ViewerOptionError(f"--web-port and --grpc-port are both {self.web_port}: give two ports")
        try:
            check_bind_host(self.bind)
        except ValueError as exc:
            raise ViewerOptionError(str(exc)) from None

    @property
    def any(self) -> bool:
        return bool(self.spawn or self.url or self.serve_web)


def has_display() -> bool:
    """Whether a native window can open here (X11 or Wayland on Linux; assumed elsewhere)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def rerun_executable() -> str:
    """The ``rerun`` binary shipped with rerun-sdk (``$RERUN_CLI_PATH`` first, as ``python -m rerun_cli``)."""
    if os.environ.get("RERUN_CLI_PATH"):
        return os.environ["RERUN_CLI_PATH"]
    import rerun_cli

    return str(Path(rerun_cli.__file__).parent / ("rerun.exe" if sys.platform.startswith("win") else "rerun"))


def port_free(host: str, port: int) -> bool:
    """Whether a server could listen on ``host:port`` now (a port another process listens on is not)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as servers do: TIME_WAIT leftovers are free
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def _ends_with_parent() -> Any:
    """A ``preexec_fn`` after which Linux sends the child SIGTERM when mrmc dies, even by SIGKILL
    (None elsewhere). ``prctl`` is looked up here, in the parent: the child only calls it."""
    if not sys.platform.startswith("linux"):
        return None
    import ctypes

    prctl = ctypes.CDLL(None, use_errno=True).prctl
    return lambda: prctl(1, signal.SIGTERM)  # 1: PR_SET_PDEATHSIG


class WebViewerProcess:
    """Rerun's web viewer over HTTP on ``host:port``, pointing at the gRPC server ``grpc_url``.

    A ``rerun --serve-web --bind HOST`` child: the SDK's own ``serve_web_viewer`` binds every
    interface and takes no address. Started on construction (ViewerOptionError, in one line,
    when it cannot listen); :meth:`close` ends it.
    """

    def __init__(self, *, host: str, port: int, grpc_url: str) -> None:
        self.host, self.port = host, port
        self._stderr = tempfile.TemporaryFile()
        cmd = [rerun_executable(), "--serve-web", "--bind", host, "--web-viewer-port", str(port), grpc_url]
        env = {**os.environ, "RERUN_APP_ONLY": "true"}
        try:
            self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                         stderr=self._stderr, env=env, preexec_fn=_ends_with_parent())
        except OSError as exc:
            self._stderr.close()
            raise ViewerOptionError(f"--serve-web: cannot start {cmd[0]}: {exc.strerror}") from None
        deadline = time.monotonic() + _WEB_VIEWER_START_S
        while True:
            if self.proc.poll() is not None:
                self._stderr.seek(0)
                lines = [ln for ln in self._stderr.read().decode(errors="replace").splitlines() if ln.strip()]
                self.close()
                raise ViewerOptionError(f"--serve-web: the web viewer did not start on {host}:{port} "
                                        f"({lines[-1].strip() if lines else f'rerun exited {self.proc.returncode}'})")
            try:
                with socket.create_connection((local_host(host), port), timeout=0.5):
                    return
            except OSError:
                if time.monotonic() > deadline:
                    self.close()
                    raise ViewerOptionError(f"--serve-web: the web viewer did not listen on {host}:{port} "
                                            f"within {_WEB_VIEWER_START_S:.0f} s") from None
                time.sleep(0.05)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._stderr.close()


@dataclass
class LiveSinks:
    """The Rerun sinks of :func:`live_sinks` and the processes serving them; ``close`` ends those."""

    sinks: list[Any] = field(default_factory=list)
    web_viewer: WebViewerProcess | None = None

    def close(self) -> None:
        web, self.web_viewer = self.web_viewer, None
        if web is not None:
            web.close()


def browser_url(options: ViewerOptions) -> str:
    """What a browser opens for ``--serve-web``: the web page, told where the recording's gRPC server is."""
    host = socket.gethostname() if is_wildcard(options.bind) else local_host(options.bind)
    host = f"[{host}]" if ":" in host else host
    grpc = urllib.parse.quote(f"rerun+http://{host}:{options.grpc_port}/proxy", safe=":/[]")
    return f"http://{host}:{options.web_port}/?url={grpc}"


def serve_web_reach_line(options: ViewerOptions) -> str | None:
    """The one line ``--serve-web --bind`` beyond loopback prints (None on loopback)."""
    return reach_line(
        f"--serve-web: the web viewer (HTTP port {options.web_port}) and the recording's gRPC server "
        f"(port {options.grpc_port})", options.bind,
        risk="with no authentication (anyone there can watch the robot's live data, and send data to the server)",
        safely=(f"keep the default 127.0.0.1 and use an SSH tunnel instead (ssh -L {options.web_port}:127.0.0.1:"
                f"{options.web_port} -L {options.grpc_port}:127.0.0.1:{options.grpc_port} THIS-MACHINE), "
                "or the secured Zenoh link (mrmc keys init) for the robot's state"))


def _listening(port: int) -> bool:
    with socket.socket() as sock:
        sock.settimeout(0.2)
        return sock.connect_ex((LOOPBACK_HOST, port)) == 0


def spawn_viewer(port: int, *, wait_s: float = 10.0) -> None:
    """Start the native viewer listening on loopback ``port`` (reusing one already there), detached.

    Not ``rerun_bindings.spawn`` (``rr.spawn``): its viewer shares this process's terminal and
    prints its own log there (about 20 lines: the renderer, fonts, the display, the gRPC
    server), which would bury the daemon's. Its output goes nowhere unless this process logs
    at debug level (``-v``). ``--bind``: without it the viewer would listen on every interface.
    """
    if _listening(port):
        return
    quiet = subprocess.DEVNULL if not log.isEnabledFor(logging.DEBUG) else None
    cmd = [rerun_executable(), "--port", str(port), "--bind", LOOPBACK_HOST, "--memory-limit", "75%",
           "--server-memory-limit", "1GiB", "--hide-welcome-screen"]
    subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=quiet, stderr=quiet, start_new_session=True,
                     env={**os.environ, "RERUN_APP_ONLY": "true"})
    deadline = time.monotonic() + wait_s
    while not _listening(port):
        if time.monotonic() > deadline:
            raise RuntimeError(f"no viewer listening on port {port} after {wait_s:g} s (-v shows its log)")
        time.sleep(0.1)


def live_sinks(rr: Any, options: ViewerOptions) -> LiveSinks:
    """The Rerun sinks ``options`` ask for (a spawned viewer and the web viewer are started here;
    close the result to end the web viewer). ViewerOptionError, in one line, when a --serve-web
    port is taken."""
    live = LiveSinks()
    if options.spawn:
        if not has_display():
            log.warning("--spawn: no display here (DISPLAY and WAYLAND_DISPLAY unset), no viewer started; "
                        "watch with --serve-web or --rerun-url, or open the .rrd later")
        else:
            try:
                spawn_viewer(options.spawn_port)
                live.sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{options.spawn_port}/proxy"))
            except Exception as exc:  # noqa: BLE001 - a viewer that cannot start must not stop the robot
                log.warning("--spawn: the Rerun viewer did not start (%s); going on without it", exc)
    if options.url:
        live.sinks.append(rr.GrpcSink(options.url))
    if options.serve_web:
        for option, port in (("--grpc-port", options.grpc_port), ("--web-port", options.web_port)):
            if not port_free(options.bind, port):
                raise ViewerOptionError(f"--serve-web: cannot listen on {options.bind}:{port}: the address is "
                                        f"already in use (choose another with {option})")
        server = rr.GrpcServerSink(bind_ip=options.bind, port=options.grpc_port)
        live.sinks.append(server)
        live.web_viewer = WebViewerProcess(host=options.bind, port=options.web_port, grpc_url=server.uri)
        log.info("web viewer: open %s in a browser", browser_url(options))
        line = serve_web_reach_line(options)
        if line is not None:
            log.warning("%s", line)
    return live


def add_viewer_arguments(parser: argparse.ArgumentParser, *, deprecated_connect: bool = False) -> None:
    """The live-viewer options every logging command shares."""
    group = parser.add_argument_group("live viewer (Rerun)")
    group.add_argument("--spawn", action="store_true",
                       help="also stream to a Rerun viewer started here (needs a display; skipped with a warning "
                            "without one)")
    group.add_argument("--rerun-url", metavar="URL",
                       help="also stream to a running Rerun viewer at URL (rerun+http://HOST:9876/proxy)")
    group.add_argument("--serve-web", action="store_true",
                       help="also serve the recording and Rerun's web viewer here, for a browser (on this machine "
                            "unless --bind)")
    group.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT,
                       help=f"--serve-web: the web viewer's HTTP port (default {DEFAULT_WEB_PORT})")
    group.add_argument("--grpc-port", type=int, default=DEFAULT_VIEWER_PORT,
                       help=f"--serve-web: the recording's gRPC port (default {DEFAULT_VIEWER_PORT})")
    add_bind_argument(group, what="--serve-web's web viewer and gRPC server")
    if deprecated_connect:
        # The old spelling of --rerun-url on `mrmc robot`; `--connect` is Zenoh's word elsewhere.
        group.add_argument("--connect", dest="deprecated_rerun_url", metavar="URL",
                           help="deprecated spelling of --rerun-url (in mrmc teleop --connect is a Zenoh endpoint)")


def viewer_options(args: argparse.Namespace) -> ViewerOptions:
    """:class:`ViewerOptions` from :func:`add_viewer_arguments`' options (raises ViewerOptionError)."""
    url = args.rerun_url
    old = getattr(args, "deprecated_rerun_url", None)
    if old:
        log.warning("--connect URL is deprecated for the Rerun viewer: use --rerun-url %s", old)
        url = url or old
    if args.bind != LOOPBACK_HOST and not args.serve_web:
        log.warning("--bind %s: only --serve-web binds it (Zenoh listens where --listen or [zenoh] listen say)",
                    args.bind)
    return ViewerOptions(spawn=args.spawn, url=url, serve_web=args.serve_web,
                         grpc_port=args.grpc_port, web_port=args.web_port, bind=args.bind)
