"""The teacher console in a team: two task robots broadcast through one router (real Zenoh
sessions on loopback); `--robot NAME` picks the one the console follows, and the console
names the others it hears."""

from __future__ import annotations

import time

import zenoh

from robot_side.link import task_wire as tw
from robot_side.link import wire
from robot_side.link.transport import Keys, loopback_endpoint, make_config
from robot_side.tasks.console_link import sample_decision
from teleop.console.app import ConsoleApp
from tests.conftest import free_tcp_port
from tools.ops.router import router_config


def _broadcast(session: zenoh.Session, robot: str, resolution: int, seq: int) -> None:
    state = tw.encode_decision(sample_decision("obstacle", resolution=resolution, decision_seq=seq), sequence=seq)
    session.put(Keys(robot=robot).state, wire.encode_state(state))


def test_the_console_follows_the_robot_it_names_and_lists_the_others():
    endpoint = loopback_endpoint(free_tcp_port())
    client = make_config(connect=[endpoint], mode="client")
    with zenoh.open(router_config(listen=[endpoint])), zenoh.open(client) as robots, \
            zenoh.open(make_config(connect=[endpoint], mode="client")) as teacher:
        # nao1 decides at low resolution, nao2 at high: what the console shows says whose it is.
        with ConsoleApp(task="obstacle", session=teacher, keys=Keys(robot="nao2")) as app, \
                ConsoleApp(task="obstacle", session=teacher, keys=Keys(robot="nao3")) as lost:
            deadline = time.monotonic() + 10.0
            seq = 0
            while time.monotonic() < deadline and not (app.decision and {"nao1", "nao2"} <= lost.robots_heard):
                seq += 1
                _broadcast(robots, "nao1", tw.LOW, seq)
                _broadcast(robots, "nao2", tw.HIGH, seq)
                time.sleep(0.05)
                app.poll_state()
                lost.poll_state()
            assert app.decision is not None and app.decision.resolution == tw.HIGH
            assert app.robots_heard >= {"nao1", "nao2"}
            assert app._link_text().startswith("nao2: robot state ")
            # A name no robot answers to: nothing shown, and the console says who is there.
            assert lost.decision is None
            assert lost._link_text() == "nao3: no robot state yet (heard: nao1, nao2; choose with --robot)"
