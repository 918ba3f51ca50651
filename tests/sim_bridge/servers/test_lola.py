"""`mrmc sim lola`: wrong maps, a stalled client and a closed socket behave as the README says a LoLA does."""

from __future__ import annotations

import socket
import time

import msgpack
import numpy as np
import pytest

from robot_side.endpoints.protocol import EndpointError
from robot_side.endpoints.lola.endpoint import LolaEndpoint
from robot_side.endpoints.lola.messages import decode_sensor_map, encode_actuator_map, unpacker
from sim_bridge.servers.lola import LolaSimServer


def _client(path) -> socket.socket:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.connect(str(path))
    sock.settimeout(1.0)
    return sock


def _next_map(sock: socket.socket, reader) -> dict:
    while True:
        for message in reader:
            return message
        reader.feed(sock.recv(65536))


def test_a_wrong_map_is_ignored_whole_and_a_good_one_applied(lola_socket_path):
    with LolaSimServer(socket_path=str(lola_socket_path)) as server:
        sock, reader = _client(lola_socket_path), unpacker()
        smap = decode_sensor_map(msgpack.packb(_next_map(sock, reader), use_single_float=True))
        before = server.position_body.copy()
        sock.sendall(msgpack.packb({"Position": [0.3] * 24}))  # one joint short
        _next_map(sock, reader)
        _next_map(sock, reader)
        assert server.wrong_maps == 1 and np.array_equal(server.position_body, before)
        goal = smap.body("Position").copy()
        goal[2] += 0.2  # LShoulderPitch
        sock.sendall(encode_actuator_map(goal, np.ones(26)))
        _next_map(sock, reader)
        _next_map(sock, reader)
        assert server.position_body[2] == pytest.approx(goal[2], abs=1e-5)
        sock.close()


def test_a_stalled_client_never_stalls_lola_and_a_closed_one_lets_the_next_in(lola_socket_path):
    with LolaSimServer(socket_path=str(lola_socket_path)) as server:
        sock = _client(lola_socket_path)
        held = server.position_body.copy()
        t0, f0 = time.monotonic(), server.frames
        time.sleep(3.5)  # reads nothing, answers nothing: the socket's buffer (~200 kB) fills
        rate_hz = (server.frames - f0) / (time.monotonic() - t0)
        assert 70.0 < rate_hz < 90.0, "LoLA keeps its 12 ms frames whatever the client does"
        assert server.dropped_frames > 0 and server.missed_answers > 0
        assert np.array_equal(server.position_body, held), "the robot holds the last values it was sent"
        sock.close()
        time.sleep(0.1)
        assert server.clients_closed == 1
        with LolaEndpoint(url=f"lola://{lola_socket_path}", stiffness_ramp_s=0.05) as ep:
            assert ep.read_sensors().joint_positions_rad.shape == (26,)
        assert server.clients == 2


def test_lola_closing_the_socket_is_a_lost_endpoint(lola_socket_path):
    server = LolaSimServer(socket_path=str(lola_socket_path)).__enter__()
    ep = LolaEndpoint(url=f"lola://{lola_socket_path}", stiffness_ramp_s=0.05)
    with ep:
        ep.command_joints(ep.read_sensors().joint_positions_rad)
        server.__exit__(None, None, None)
        with pytest.raises(EndpointError, match="LoLA closed the socket"):
            for _ in range(100):
                ep.command_joints(ep.read_sensors().joint_positions_rad)
                time.sleep(0.02)
    assert ep.bridge_exit_code == 3
