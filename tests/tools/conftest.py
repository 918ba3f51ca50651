"""A real daemon session on the stand-in robot, taught over real Zenoh, recorded to an .rrd; a
terminal's Ctrl-C sent to an experiment's process group."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest
import zenoh

from robot_side.link import wire
from robot_side.config import EndpointConfig, WalkConfig, ZenohConfig, load_config
from robot_side.daemon import run_daemon
from robot_side.link.transport import Keys, loopback_endpoint, make_config
from tools.ops.scripted_session import free_tcp_port


def _teach(port: int, stop: threading.Event, bursts_s: Sequence[float],
           values: Callable[[int], tuple[float, ...]], sender_id: int) -> None:
    """Listen where the daemon connects; once it ticks, send ``values(seq)`` with the deadman
    held for each burst, with 0.3 s pauses (and 0.2 s of no teacher first)."""
    with zenoh.open(make_config(listen=[loopback_endpoint(port)])) as session:
        keys = Keys("mrmc", "testbot")
        pub = session.declare_publisher(keys.correction)
        states = []
        sub = session.declare_subscriber(keys.state, lambda sample: states.append(1))
        deadline = time.monotonic() + 10.0
        while not states and time.monotonic() < deadline:  # the daemon is ticking
            time.sleep(0.01)
        sub.undeclare()
        time.sleep(0.2)
        for burst, length_s in enumerate(bursts_s):
            t_end = time.monotonic() + length_s
            seq = burst * 1000
            while time.monotonic() < t_end and not stop.is_set():
                sample = wire.CorrectionSample(seq, time.monotonic_ns(), sender_id, values(seq), 0, True)
                pub.put(wire.encode_correction(sample))
                seq += 1
                time.sleep(0.004)
            time.sleep(0.3)
        stop.wait(3.0)


def record_taught_session(rrd: Path, *, bursts_s: Sequence[float],
                          values: Callable[[int], tuple[float, ...]], sender_id: int = 3, body: bool = True):
    """Run the daemon 2 s on the stand-in with a teacher thread; return its summary
    (``body=False``: without the 3D body, [log] body)."""
    port = free_tcp_port()
    base = load_config()
    config = dataclasses.replace(
        base, zenoh=ZenohConfig("mrmc", "testbot", (), (loopback_endpoint(port),)),
        walk=WalkConfig(cycle="standing"), endpoint=EndpointConfig(url="standin"),
        log=dataclasses.replace(base.log, body=body))
    stop = threading.Event()
    thread = threading.Thread(target=_teach, args=(port, stop, bursts_s, values, sender_id))
    thread.start()
    try:
        return run_daemon(config, seconds=2.0, record_path=rrd)
    finally:
        stop.set()
        thread.join()


@pytest.fixture(scope="session")
def taught_session():
    """``record_taught_session`` for tests (conftest modules are not importable here)."""
    return record_taught_session


def send_ctrl_c(proc: subprocess.Popen, timeout_s: float = 30.0) -> tuple[str, str, float]:
    """SIGINT to ``proc``'s process group (started with ``start_new_session``), as a terminal's
    Ctrl-C reaches the driver and its workers at once; its stdout, stderr and seconds to exit.
    A process still running after ``timeout_s`` is killed (and the test fails on its exit code)."""
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    try:
        stdout, stderr = proc.communicate(timeout=timeout_s)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    return stdout, stderr, time.monotonic() - t0


@pytest.fixture
def ctrl_c():
    """``send_ctrl_c`` for tests."""
    return send_ctrl_c
