"""``mrmc bench transport``: one-way latency and loss of the teacher stream, Zenoh vs raw UDP.

Two processes on loopback: this one receives, a child process sends correction samples at
``--rate-hz`` for ``--seconds`` over Zenoh (the real key, the real wire encoding, the QoS and
transport the publisher uses) and the same stream over a raw UDP socket as the baseline,
in alternating blocks of ``BLOCK_S`` (Zenoh first): on a shared machine whose load changes
during the run, both streams see the same conditions, so their ratio means something.
Both processes read the same system-wide monotonic clock, so receipt time minus the
sample's ``t_send_mono_ns`` is the one-way latency. The receiver only stamps and stores in
its callback/thread; decoding and statistics happen after the run.

With ``--zenoh-config FILE`` a third stream joins the blocks: the same publisher over the
link that file describes (e.g. ``robot.json5`` of ``mrmc keys init``: mutual TLS and the
access-control policy), its sender using ``--sender-zenoh-config`` (a teacher's file). Both
files keep their protocol and host; only the port is replaced with a free one. The key is
``<prefix>/<--robot>/teleop/correction``, so a policy that admits a teacher on that robot's
``teleop/**`` admits the benchmark. The plain TCP stream of the same run is the baseline.
"""

from __future__ import annotations

import argparse
import json
import logging
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass

import zenoh

from robot_side.link import wire
from robot_side.common.pacing import RatePacer
from robot_side.common.stats import percentiles
from robot_side.link.transport import (
    DEFAULT_ROBOT,
    Keys,
    ZenohConfigError,
    declare_correction_publisher,
    load_config_file,
    loopback_endpoint,
    make_config,
)
from teleop.publisher import DEFAULT_SPIN_S

log = logging.getLogger("mrmc.bench.transport")

_WARMUP_S = 0.8
_DRAIN_S = 0.5
BLOCK_S = 0.5


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _blocks(count: int, block: int) -> list[tuple[int, int]]:
    """``(first_sequence, n)`` blocks covering ``0 .. count-1``."""
    block = max(1, int(block))
    return [(first, min(block, count - first)) for first in range(0, count, block)]


def _stream(sends, rate_hz: float, count: int, block: int) -> list[int]:
    """Send ``count`` paced samples per transport, alternating blocks of ``block`` between
    the ``send(bytes)`` callables; returns how many were late per transport."""
    pacer = RatePacer(rate_hz, spin_s=DEFAULT_SPIN_S)  # paced as `mrmc teleop` paces
    pacer.wait_next()
    values = (0.01, -0.02, 0.03, -0.04)
    late = [0] * len(sends)
    for first, n in _blocks(count, block):
        for i, send in enumerate(sends):
            before = pacer.late
            for seq in range(first, first + n):
                msg = wire.CorrectionSample(seq, time.monotonic_ns(), 1, values, 0, True)
                send(wire.encode_correction(msg))
                pacer.wait_next()
            late[i] += pacer.late - before
    return late


def configured_link(path: str, *, port: int, side: str) -> tuple[zenoh.Config, str]:
    """The configuration in ``path`` with its ``side`` ("listen" or "connect") endpoint moved to
    ``port`` (protocol and host kept; the other side's endpoints cleared); and that endpoint."""
    conf = load_config_file(path)
    endpoints = json.loads(conf.get_json(f"{side}/endpoints"))
    if isinstance(endpoints, dict):  # zenoh's per-mode default table: nothing set in the file
        endpoints = []
    first = endpoints[0] if endpoints else "tcp/127.0.0.1:0"
    endpoint = f"{first.rpartition(':')[0]}:{port}"
    other = "connect" if side == "listen" else "listen"
    conf.insert_json5(f"{side}/endpoints", json.dumps([endpoint]))
    conf.insert_json5(f"{other}/endpoints", "[]")
    return conf, endpoint


def run_sender(*, zenoh_port: int, udp_port: int, rate_hz: float, seconds: float, key: str,
               cfg_port: int | None = None, sender_zenoh_config: str | None = None) -> None:
    """The child process: the streams, interleaved in blocks, then a drain."""
    count = int(rate_hz * seconds)
    target = ("127.0.0.1", udp_port)
    cfg_session = None
    if sender_zenoh_config is not None and cfg_port is not None:
        cfg_session = zenoh.open(configured_link(sender_zenoh_config, port=cfg_port, side="connect")[0])
    try:
        with zenoh.open(make_config(connect=[loopback_endpoint(zenoh_port)])) as session, \
                socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            # Bound to loopback before the first send, or the kernel binds it to every interface.
            sock.bind(("127.0.0.1", 0))
            pubs = [declare_correction_publisher(session, key)]
            if cfg_session is not None:
                pubs.append(declare_correction_publisher(cfg_session, key))
            time.sleep(_WARMUP_S)
            late = _stream([*(p.put for p in pubs), lambda b: sock.sendto(b, target)], rate_hz, count,
                           int(rate_hz * BLOCK_S))
            time.sleep(_DRAIN_S)
            for p in pubs:
                p.undeclare()
    finally:
        if cfg_session is not None:
            cfg_session.close()
    print(f"sender done, late per stream (zenoh{', configured' if cfg_session else ''}, udp): {late}",
          file=sys.stderr)


@dataclass
class Received:
    """What a stamping subscription received: receipt times (this host's monotonic clock) and payloads."""

    t_recv_ns: list[int]
    payloads: list[bytes]


def _latency_stats(rx: Received) -> tuple[dict[str, float], set[int]]:
    lat_ms, seqs = [], set()
    for t_ns, data in zip(rx.t_recv_ns, rx.payloads):
        msg = wire.decode_correction(data)
        seqs.add(msg.sequence)
        lat_ms.append((t_ns - msg.t_send_mono_ns) / 1e6)
    return percentiles(lat_ms), seqs


def stamper(rx: Received):
    """A Zenoh callback that only stamps and stores into ``rx`` (decoding comes after the run)."""

    def on_sample(sample: zenoh.Sample) -> None:
        # Hand over only: stamp and store.
        rx.t_recv_ns.append(time.monotonic_ns())
        rx.payloads.append(sample.payload.to_bytes())
    return on_sample


def run(*, rate_hz: float = 1000.0, seconds: float = 10.0, zenoh_config: str | None = None,
        sender_zenoh_config: str | None = None, robot: str = DEFAULT_ROBOT) -> dict:
    zenoh_port, udp_port = _free_port(socket.SOCK_STREAM), _free_port(socket.SOCK_DGRAM)
    key = Keys(robot=robot).correction
    expected = int(rate_hz * seconds)
    zrx, urx, crx = Received([], []), Received([], []), Received([], [])
    cfg_port = _free_port(socket.SOCK_STREAM) if zenoh_config is not None else None
    cfg_session = cfg_endpoint = None
    if zenoh_config is not None:
        cfg_conf, cfg_endpoint = configured_link(zenoh_config, port=cfg_port, side="listen")
        cfg_session = zenoh.open(cfg_conf)
        cfg_sub = cfg_session.declare_subscriber(key, zenoh.handlers.Callback(stamper(crx), indirect=False))

    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    udp.bind(("127.0.0.1", udp_port))
    udp.settimeout(0.2)
    stop = threading.Event()

    def udp_loop() -> None:
        while not stop.is_set():
            try:
                data = udp.recv(2048)
            except TimeoutError:
                continue
            urx.t_recv_ns.append(time.monotonic_ns())
            urx.payloads.append(data)

    thread = threading.Thread(target=udp_loop, name="udp-rx", daemon=True)
    thread.start()
    cmd = [sys.executable, "-m", "tools.bench.transport", "--sender", "--zenoh-port", str(zenoh_port),
           "--udp-port", str(udp_port), "--rate-hz", str(rate_hz), "--seconds", str(seconds), "--key", key]
    if cfg_session is not None:
        cmd += ["--cfg-port", str(cfg_port), "--sender-zenoh-config", str(sender_zenoh_config or zenoh_config)]
    try:
        with zenoh.open(make_config(listen=[loopback_endpoint(zenoh_port)])) as session:
            # Stamp in Zenoh's own receive thread (indirect=False): the default indirect callback
            # adds a hop to a Python thread that no part of the stack uses (the daemon's intake
            # reads a RingChannel), and it is the latency of the transport that is measured here.
            sub = session.declare_subscriber(key, zenoh.handlers.Callback(stamper(zrx), indirect=False))
            log.info("sending %d samples at %.0f Hz over Zenoh and over UDP, in alternating %.1f s blocks",
                     expected, rate_hz, BLOCK_S)
            child = subprocess.Popen(cmd, stderr=sys.stderr, stdout=subprocess.DEVNULL)
            total_s = 2 * seconds + _WARMUP_S + _DRAIN_S + 30
            deadline = time.monotonic() + total_s
            while child.poll() is None:
                if time.monotonic() > deadline:
                    child.kill()
                    raise RuntimeError("sender did not finish in time")
                time.sleep(0.5)
                log.info("received %d zenoh, %s%d udp samples", len(zrx.payloads),
                         f"{len(crx.payloads)} configured, " if cfg_session is not None else "", len(urx.payloads))
            time.sleep(0.3)
            sub.undeclare()
            if child.returncode != 0:
                raise RuntimeError(f"sender exited with {child.returncode}")
    finally:
        stop.set()
        thread.join(timeout=2)
        udp.close()
        if cfg_session is not None:
            cfg_sub.undeclare()
            cfg_session.close()
    z_lat, z_seqs = _latency_stats(zrx)
    u_lat, u_seqs = _latency_stats(urx)
    result = {
        "rate_hz": rate_hz,
        "sent": expected,
        "received": len(z_seqs),
        "loss": 1.0 - len(z_seqs) / expected if expected else 0.0,
        "latency_ms": z_lat,
        "udp_received": len(u_seqs),
        "udp_latency_ms": u_lat,
        "interleave_block_s": BLOCK_S,
        "p99_ratio_vs_udp": z_lat["p99"] / u_lat["p99"] if z_lat["p99"] and u_lat["p99"] else None,
        "key": key,
    }
    if cfg_session is not None:
        c_lat, c_seqs = _latency_stats(crx)
        result["configured"] = {
            "zenoh_config": str(zenoh_config), "sender_zenoh_config": str(sender_zenoh_config or zenoh_config),
            "endpoint": cfg_endpoint, "received": len(c_seqs),
            "loss": 1.0 - len(c_seqs) / expected if expected else 0.0, "latency_ms": c_lat,
            "p99_ratio_vs_plain_tcp": c_lat["p99"] / z_lat["p99"] if c_lat["p99"] and z_lat["p99"] else None,
        }
    return result


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--zenoh-config", metavar="FILE", default=None,
                        help="also stream over the link this Zenoh configuration describes (the receiving side, "
                             "e.g. robot.json5 of mrmc keys init), beside plain TCP in the same run")
    parser.add_argument("--sender-zenoh-config", metavar="FILE", default=None,
                        help="the sending side's configuration for --zenoh-config (e.g. a teacher's .json5; "
                             "default: the same file)")
    parser.add_argument("--robot", default=DEFAULT_ROBOT,
                        help=f"robot name in the key (default {DEFAULT_ROBOT}; an access policy must admit it)")
    parser.add_argument("--rate-hz", type=float, default=1000.0, help="samples per second on each stream (default 1000)")
    parser.add_argument("--seconds", type=float, default=10.0, help="length of the measurement (default 10)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    if args.sender_zenoh_config and not args.zenoh_config:
        print("mrmc bench transport: --sender-zenoh-config needs --zenoh-config", file=sys.stderr)
        return 2
    try:
        result = run(rate_hz=args.rate_hz, seconds=args.seconds, zenoh_config=args.zenoh_config,
                     sender_zenoh_config=args.sender_zenoh_config, robot=args.robot)
    except ZenohConfigError as exc:
        print(f"mrmc bench transport: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result))
    else:
        z, u = result["latency_ms"], result["udp_latency_ms"]
        print(f"sent {result['sent']}  received {result['received']}  loss {result['loss']:.4%}")
        rows = [("zenoh", z), ("udp  ", u)]
        if "configured" in result:
            c = result["configured"]
            print(f"configured ({c['endpoint']}, {c['zenoh_config']}): received {c['received']}  loss {c['loss']:.4%}")
            rows.insert(1, ("conf ", c["latency_ms"]))
        for name, st in rows:
            cells = "  ".join(f"{k} {'n/a' if st[k] is None else f'{st[k]:.3f}'}" for k in ("p50", "p99", "max"))
            print(f"{name} one-way ms  {cells}")
    return 0


def _sender_main(argv: list[str]) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--sender", action="store_true")
    p.add_argument("--zenoh-port", type=int, required=True)
    p.add_argument("--udp-port", type=int, required=True)
    p.add_argument("--rate-hz", type=float, required=True)
    p.add_argument("--seconds", type=float, required=True)
    p.add_argument("--key", required=True)
    p.add_argument("--cfg-port", type=int, default=None)
    p.add_argument("--sender-zenoh-config", default=None)
    a = p.parse_args(argv)
    run_sender(zenoh_port=a.zenoh_port, udp_port=a.udp_port, rate_hz=a.rate_hz, seconds=a.seconds, key=a.key,
               cfg_port=a.cfg_port, sender_zenoh_config=a.sender_zenoh_config)
    return 0


if __name__ == "__main__":
    sys.exit(_sender_main(sys.argv[1:]))
