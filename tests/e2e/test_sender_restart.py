"""A teacher restarted with the same sender id, as a client written from the README's wire format
alone sees it: a real ``mrmc robot`` process, each run a new Zenoh session and a new wire session."""

from __future__ import annotations

import struct
import threading
import time

import zenoh

from robot_side.link import wire
from robot_side.link.transport import Keys, loopback_endpoint, make_config
from tools.bench.fault_rig import start_daemon
from tools.ops.scripted_session import free_tcp_port

SENDER = 7
RUNS = 6  # the first and five restarts
RUN_S = 2.0
# The README's version-3 correction: header, then sender_id, session, buttons, deadman, space, n, pad.
_HEADER = struct.Struct("<2sBBIq")
_BODY = struct.Struct("<IIIBBBx")


def _correction(seq: int, session: int, values: tuple[float, ...], deadman: bool = True) -> bytes:
    return (_HEADER.pack(b"MR", 3, 1, seq, time.monotonic_ns())
            + _BODY.pack(SENDER, session, 0, int(deadman), 0, len(values)) + struct.pack(f"<{len(values)}f", *values))


class _States:
    """The robot's state broadcasts as received (tick, applied correction, holder)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.seen: list[wire.RobotState] = []

    def __call__(self, sample) -> None:
        s = wire.decode_state(sample.payload.to_bytes())
        with self.lock:
            self.seen.append(s)

    def newest_tick(self) -> int:
        with self.lock:
            return self.seen[-1].tick

    def snapshot(self) -> list[wire.RobotState]:
        with self.lock:
            return list(self.seen)


def _wait_linked(session, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not list(session.info.peers_zid()):
        assert time.monotonic() < deadline, "no link to the daemon"
        time.sleep(0.01)
    time.sleep(0.3)  # the daemon's subscription reaches the new session


def test_the_same_sender_restarted_five_times_applies_within_two_ticks_and_nothing_counts_reordered():
    port = free_tcp_port()
    daemon = start_daemon(port, endpoint="standin", seconds=30)
    states = _States()
    watcher = zenoh.open(make_config(connect=[loopback_endpoint(port)]))
    keys = Keys()
    try:
        watcher.declare_subscriber(keys.state, states)
        deadline = time.monotonic() + 30
        while not states.snapshot():
            assert time.monotonic() < deadline and daemon.proc.poll() is None, "the daemon never broadcast"
            time.sleep(0.02)
        t_first = time.monotonic()
        firsts: list[tuple[int, float]] = []  # (robot tick when the run's first sample left, its value)
        for run in range(RUNS):
            value = 0.02 * (run + 1)  # each run's own correction, to tell them apart at the robot
            with zenoh.open(make_config(connect=[loopback_endpoint(port)])) as teacher:
                pub = teacher.declare_publisher(keys.correction)
                _wait_linked(teacher)
                session = 1000 + run  # a new run, a new session number; the sequence starts at 0 again
                firsts.append((states.newest_tick(), value))
                t_end = time.monotonic() + RUN_S
                seq = 0
                while time.monotonic() < t_end:
                    pub.put(_correction(seq, session, (value, 0.0, 0.0, 0.0)))
                    seq += 1
                    time.sleep(0.001)
                # teleop's last sample: the deadman let go.
                pub.put(_correction(seq, session, (0.0, 0.0, 0.0, 0.0), deadman=False))
            time.sleep(0.3 if run % 2 else 0.0)
        elapsed_s = time.monotonic() - t_first
        assert elapsed_s < 30
        time.sleep(0.2)
        seen = states.snapshot()
    finally:
        watcher.close()
        rc, out, err = daemon.stop()
    summary = daemon.json_summary(out)
    assert rc == 0 and summary is not None, err[-2000:]
    lags = []
    for run, (tick0, value) in enumerate(firsts):
        applied = next(s.tick for s in seen if s.tick > tick0 and abs(s.action[0] - value) < 1e-6)
        lags.append(applied - tick0)
        # The first tick that can see a sample is the one after it left: tick0 + 1.
        assert applied - tick0 <= 2, f"run {run}: applied at tick {applied}, first sample after tick {tick0}"
        holding = [s for s in seen if s.tick >= applied and abs(s.action[0] - value) < 1e-6]
        assert all(s.holder_id == SENDER for s in holding)
        assert any(e.sender_id == SENDER and e.status == "holder" for e in holding[-1].senders)
    print(f"{RUNS - 1} restarts in {elapsed_s:.1f} s; ticks from each run's first sample to its correction "
          f"applied: {lags}; intake {summary['intake']}")
    intake = summary["intake"]
    assert intake["reordered"] == 0 and intake["restarts"] == RUNS - 1, intake
    assert summary["rejected"] == 0, summary["rejected_by_reason"]
