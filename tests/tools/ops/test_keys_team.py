"""`mrmc keys init --router`: a team's certificates and the router's access control, used by real
Zenoh sessions on loopback (a router opened as `mrmc router` opens it, clients from the written
files): each teacher reaches only its own robot, an observer sees all and corrects none."""

from __future__ import annotations

import json
import threading
import time

import pytest
import zenoh

from robot_side.link.transport import Keys, load_config_file
from tests.conftest import free_tcp_port
from tools.cli import main as mrmc
from tools.ops.keys import init_team_keys, parse_team
from tools.ops.router import router_config

ROBOTS = ["nao1", "nao2"]
TEAM = {"alice": "nao1", "bob": "nao2"}
PUTS = 20
PROBE = b"route up?"


class Counter:
    """Samples a subscription received, by key, of the measured puts (payloads other than PROBE)."""

    def __init__(self) -> None:
        self.by_key: dict[str, int] = {}
        self.probes: dict[str, int] = {}
        self._lock = threading.Lock()

    def __call__(self, sample: zenoh.Sample) -> None:
        table = self.probes if sample.payload.to_bytes() == PROBE else self.by_key
        with self._lock:
            key = str(sample.key_expr)
            table[key] = table.get(key, 0) + 1

    def get(self, key: str) -> int:
        with self._lock:
            return self.by_key.get(key, 0)


def _wait(predicate, timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


def test_a_teacher_reaches_only_its_own_robot_and_an_observer_sees_all(tmp_path):
    port = free_tcp_port()
    issued = init_team_keys(tmp_path / "team", robots=ROBOTS, team=TEAM, observers=["coach"],
                            listen=f"tls/127.0.0.1:{port}")
    keys = {r: Keys(robot=r) for r in ROBOTS}
    router = zenoh.open(router_config(listen=[], config_file=str(issued.router_config)))
    sessions: dict[str, zenoh.Session] = {}
    try:
        for name, path in [*issued.robot_configs.items(), *issued.peer_configs.items()]:
            sessions[name] = zenoh.open(load_config_file(path))
        got = {name: Counter() for name in sessions}
        subs = [sessions[r].declare_subscriber(f"mrmc/{r}/**", got[r]) for r in ROBOTS]
        subs += [sessions[t].declare_subscriber("mrmc/**", got[t]) for t in (*TEAM, "coach")]
        # Every subscription known at the router (a robot's state reaches its teacher and the
        # observer, a teacher's correction its robot) before the measured puts.
        for sender, key, readers in [("nao1", keys["nao1"].state, ("alice", "coach")),
                                     ("nao2", keys["nao2"].state, ("bob", "coach")),
                                     ("alice", keys["nao1"].correction, ("nao1",)),
                                     ("bob", keys["nao2"].correction, ("nao2", "coach"))]:
            assert _wait(lambda: (sessions[sender].put(key, PROBE) or True)
                         and all(got[r].probes.get(key, 0) for r in readers)), (sender, key)
        for _ in range(PUTS):
            sessions["alice"].put(keys["nao1"].correction, b"alice for nao1")
            sessions["alice"].put(keys["nao2"].correction, b"alice for nao2")   # not her robot
            sessions["bob"].put(keys["nao2"].correction, b"bob for nao2")
            sessions["coach"].put(keys["nao1"].correction, b"an observer's correction")
            sessions["alice"].put(keys["nao2"].stop, b"alice stops nao2")       # not her robot either
            sessions["coach"].put(keys["nao2"].stop, b"the observer stops nao2")
            sessions["nao1"].put(keys["nao1"].state, b"nao1 state")
            sessions["nao2"].put(keys["nao2"].state, b"nao2 state")
            time.sleep(0.005)
        # The last robot state reaches the observer once everything before it on that link has.
        assert _wait(lambda: got["coach"].get(keys["nao2"].state) >= PUTS)
        time.sleep(0.3)

        def new(name: str, key: str) -> int:
            return got[name].get(key)

        # nao1 gets its teacher's corrections, never the observer's; nao2 its own teacher's, not alice's.
        assert new("nao1", keys["nao1"].correction) == PUTS
        assert new("nao2", keys["nao2"].correction) == PUTS
        # nao2 is stopped by the observer only: alice's STOP for a robot not hers is refused too.
        assert new("nao2", keys["nao2"].stop) == PUTS
        # A teacher reads its own robot only; the observer reads every robot and both teachers' streams.
        assert new("alice", keys["nao1"].state) == PUTS and new("alice", keys["nao2"].state) == 0
        assert new("bob", keys["nao2"].state) == PUTS and new("bob", keys["nao1"].state) == 0
        assert new("bob", keys["nao2"].correction) == PUTS  # (its own puts, delivered in its own session)
        assert new("coach", keys["nao1"].state) == PUTS and new("coach", keys["nao2"].state) == PUTS
        assert new("coach", keys["nao2"].correction) == PUTS  # bob's only
    finally:
        for s in sessions.values():
            s.close()
        router.close()


def test_the_team_files_say_who_corrects_which_robot(tmp_path, capsys):
    rc = mrmc(["keys", "init", str(tmp_path / "t"), "--router", "--robot", "nao1", "--robot", "nao2",
               "--teacher", "alice:nao1", "--teacher", "bob:nao2", "--observer", "coach"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "mrmc robot --robot nao2 --zenoh-config" in out and "mrmc teleop --robot nao1" in out
    router = json.loads((tmp_path / "t" / "router.json5").read_text())
    assert router["mode"] == "router" and router["listen"]["endpoints"] == ["tls/127.0.0.1:7447"]
    subjects = {s["id"]: s["cert_common_names"] for s in router["access_control"]["subjects"]}
    assert subjects["nao1_teachers"] == ["alice"] and subjects["nao2_teachers"] == ["bob"]
    for name in ("nao1", "nao2", "alice", "bob", "coach"):
        client = json.loads((tmp_path / "t" / f"{name}.json5").read_text())
        assert client["mode"] == "client" and client["connect"]["endpoints"] == ["tls/127.0.0.1:7447"]
        assert "access_control" not in client


@pytest.mark.parametrize("argv, why", [
    (["--robot", "nao1", "--robot", "nao2", "--teacher", "a:nao1"], "several robots share one router"),
    (["--router", "--robot", "nao1", "--robot", "nao2", "--teacher", "a"], "name its robot"),
    (["--router", "--robot", "nao1", "--teacher", "a:nao3"], "no --robot nao3"),
    (["--router", "--robot", "router", "--teacher", "a"], "is taken"),
    (["--robot", "nao1", "--teacher", "a:nao2"], "the robot here is nao1"),
])
def test_a_team_that_does_not_add_up_is_one_line_and_exit_2(tmp_path, capsys, argv, why):
    assert mrmc(["keys", "init", str(tmp_path / "t"), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mrmc keys init: ") and why in err[0]
    assert not (tmp_path / "t" / "ca.key").exists()


def test_parse_team():
    assert parse_team(["nao"], ["alice", "bob:nao"]) == {"alice": "nao", "bob": "nao"}
    with pytest.raises(ValueError, match="given twice"):
        parse_team(["nao"], ["alice", "alice"])
