"""Fixtures for the robot-side tests: real Zenoh sessions on loopback, and a daemon config."""

import dataclasses

import pytest
import zenoh

from robot_side.config import EndpointConfig, WalkConfig, ZenohConfig, load_config
from robot_side.transport import loopback_endpoint, make_config


@pytest.fixture
def robot_session(tcp_port):
    """A session listening on 127.0.0.1:<free port>, as the daemon's would."""
    with zenoh.open(make_config(listen=[loopback_endpoint(tcp_port)])) as session:
        yield session


@pytest.fixture
def connect_teacher(tcp_port):
    """Open teacher-side sessions that connect to the free port; all closed at teardown."""
    sessions = []

    def _open():
        s = zenoh.open(make_config(connect=[loopback_endpoint(tcp_port)]))
        sessions.append(s)
        return s

    yield _open
    for s in sessions:
        s.close()


@pytest.fixture
def daemon_config(tcp_port):
    """The default config on a free port with the synthetic standing cycle and the stand-in."""
    config = load_config()
    return dataclasses.replace(
        config,
        zenoh=ZenohConfig(config.zenoh.prefix, "testbot", (loopback_endpoint(tcp_port),), ()),
        walk=WalkConfig(cycle="standing"),
        endpoint=EndpointConfig(url="standin"),
    )
