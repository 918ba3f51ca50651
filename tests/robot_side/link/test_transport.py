"""make_config's transports: both modes carry the correction stream; the mode is in the config."""

import time

import pytest
import zenoh

from robot_side.link import wire
from robot_side.config import load_config
from robot_side.link.transport import (
    Keys,
    declare_correction_publisher,
    loopback_endpoint,
    make_config,
)


def _config_value(conf: zenoh.Config, key: str) -> str:
    return str(conf.get_json(key)).strip().lower()


def test_lowlatency_is_the_default_and_turns_qos_off():
    on, off = make_config(), make_config(lowlatency=False)
    assert _config_value(on, "transport/unicast/lowlatency") == "true"
    assert _config_value(on, "transport/unicast/qos/enabled") == "false"
    assert _config_value(off, "transport/unicast/lowlatency") == "false"


@pytest.mark.parametrize("lowlatency", [True, False])
def test_correction_stream_arrives_in_either_mode(tcp_port, lowlatency):
    key = Keys(robot="transport-test").correction
    got: list[bytes] = []
    endpoint = loopback_endpoint(tcp_port)
    with zenoh.open(make_config(listen=[endpoint], lowlatency=lowlatency)) as robot, \
            zenoh.open(make_config(connect=[endpoint], lowlatency=lowlatency)) as teacher:
        sub = robot.declare_subscriber(key, lambda s: got.append(s.payload.to_bytes()))
        pub = declare_correction_publisher(teacher, key)
        deadline = time.monotonic() + 5.0
        seq = 0
        while len(got) < 20 and time.monotonic() < deadline:
            pub.put(wire.encode_correction(wire.CorrectionSample(seq, time.monotonic_ns(), 7, (0.1, 0, 0, 0), 0, True)))
            seq += 1
            time.sleep(0.005)
        sub.undeclare()
    assert len(got) >= 20
    decoded = [wire.decode_correction(b) for b in got]
    assert all(m.sender_id == 7 for m in decoded)
    assert [m.sequence for m in decoded] == sorted(m.sequence for m in decoded)


def test_daemon_config_carries_the_transport_mode(tmp_path):
    cfg = tmp_path / "robot.toml"
    cfg.write_text("[zenoh]\nlowlatency = false\n")
    assert load_config(cfg).zenoh.lowlatency is False
    cfg.write_text('[zenoh]\nlowlatency = "yes"\n')
    with pytest.raises(Exception, match="lowlatency"):
        load_config(cfg)


def test_zenoh_config_file_precedence_and_errors(tmp_path, monkeypatch):
    import pytest as _pytest

    from robot_side.link.transport import ZenohConfigError, command_line_config, config_file_from, make_config

    env_file = tmp_path / "env.json5"
    env_file.write_text('{mode: "client"}')
    flag_file = tmp_path / "flag.json5"
    flag_file.write_text('{mode: "peer", listen: {endpoints: ["tcp/127.0.0.1:5"]}}')
    monkeypatch.delenv("ZENOH_CONFIG", raising=False)
    assert config_file_from(None) is None
    monkeypatch.setenv("ZENOH_CONFIG", str(env_file))
    assert config_file_from(None) == env_file                       # $ZENOH_CONFIG
    assert config_file_from(None, "cfg.json5").name == "cfg.json5"  # [zenoh] config_file beats it
    assert config_file_from(flag_file, "cfg.json5") == flag_file     # --zenoh-config beats both
    assert command_line_config(None, listen=None, connect=None).get_json("mode") == '"client"'
    conf = command_line_config(str(flag_file), listen=None, connect=["tcp/127.0.0.1:6"])
    # The file's settings stand; an explicit --connect replaces its connect endpoints.
    assert conf.get_json("listen/endpoints") == '["tcp/127.0.0.1:5"]'
    assert conf.get_json("connect/endpoints") == '["tcp/127.0.0.1:6"]'
    bad = tmp_path / "bad.json5"
    bad.write_text("{bogus: 1}")
    with _pytest.raises(ZenohConfigError, match=r"bad.json5: not a usable Zenoh configuration \(.*bogus"):
        make_config(config_file=bad)
    with _pytest.raises(ValueError, match="allowed values are peer, client"):
        make_config(mode="router")
