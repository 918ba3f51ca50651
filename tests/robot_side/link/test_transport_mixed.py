"""Peers with different transport settings (low-latency vs Zenoh's default) still exchange every sample.

The README once said such a peer "cannot open a session"; measured here with zenoh-python 1.x on
loopback, a low-latency daemon and a default teacher (and the reverse) open a session and carry
every sample of a 1 kHz stream in both directions, in order.
"""

import time

import pytest
import zenoh

from robot_side.link import wire
from robot_side.link.transport import Keys, declare_correction_publisher, loopback_endpoint, make_config

SAMPLES = 300


@pytest.mark.parametrize(("robot_lowlatency", "teacher_lowlatency"), [(True, False), (False, True)],
                         ids=["lowlatency-robot+default-teacher", "default-robot+lowlatency-teacher"])
def test_mixed_transport_peers_exchange_every_sample(tcp_port, robot_lowlatency, teacher_lowlatency):
    keys = Keys(robot="mixed-transport")
    endpoint = loopback_endpoint(tcp_port)
    at_robot: list[int] = []
    at_teacher: list[int] = []
    with zenoh.open(make_config(listen=[endpoint], lowlatency=robot_lowlatency)) as robot, \
            zenoh.open(make_config(connect=[endpoint], lowlatency=teacher_lowlatency)) as teacher:
        robot.declare_subscriber(keys.correction,
                                 lambda s: at_robot.append(wire.decode_correction(s.payload.to_bytes()).sequence))
        teacher.declare_subscriber(keys.state, lambda s: at_teacher.append(int(s.payload.to_bytes())))
        pub = declare_correction_publisher(teacher, keys.correction)
        state = robot.declare_publisher(keys.state)
        deadline = time.monotonic() + 5.0
        while not list(teacher.info.peers_zid()) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert list(robot.info.peers_zid()) and list(teacher.info.peers_zid()), "no session between the peers"
        time.sleep(0.3)  # both subscriptions known to the other side
        for seq in range(SAMPLES):
            pub.put(wire.encode_correction(wire.CorrectionSample(seq, time.monotonic_ns(), 9, (0.01, 0, 0, 0), 0,
                                                                 True)))
            state.put(str(seq).encode())
            time.sleep(0.001)
        deadline = time.monotonic() + 3.0
        while (len(at_robot) < SAMPLES or len(at_teacher) < SAMPLES) and time.monotonic() < deadline:
            time.sleep(0.01)
    assert at_robot == list(range(SAMPLES))
    assert at_teacher == list(range(SAMPLES))
