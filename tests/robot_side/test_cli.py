"""`mrmc robot` exit codes and its one JSON object, called in-process."""

import json

from robot_side.link.transport import loopback_endpoint
from tools.cli import main
from tools.ops.scripted_session import free_tcp_port


def test_bad_config_exits_2_naming_the_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[loop]\nrate_hz = -1\n")
    assert main(["robot", "--endpoint", "standin", "--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "[loop] rate_hz" in err


def test_missing_policy_exits_2(tmp_path, capsys):
    assert main(["robot", "--endpoint", "standin", "--policy", str(tmp_path / "none.npz")]) == 2
    assert "none.npz" in capsys.readouterr().err


def test_lost_robot_exits_3_with_the_summary(tmp_path, tcp_port, capsys):
    cfg = tmp_path / "lost.toml"
    cfg.write_text('[walk]\ncycle = "standing"\n[endpoint]\nurl = "standin"\n'
                   '[endpoint.options]\nlost_after_ticks = 5\n')
    rc = main(["robot", "--config", str(cfg), "--seconds", "1", "--listen", loopback_endpoint(tcp_port), "--json"])
    out = capsys.readouterr().out
    assert rc == 3
    summary = json.loads(out)
    assert summary["ticks"] == 5 and "lost" in summary["endpoint_error"]


def test_unreachable_robot_is_a_one_line_error_and_exit_3(tcp_port, capsys):
    import pytest

    pytest.importorskip("qi")
    # Nothing listens on tcp_port: the endpoint cannot start. The daemon listens on a port of its own
    # (a free one: tcp_port + 1 was once taken in CI, and a session that cannot listen exits 2).
    listen_port = free_tcp_port()
    while listen_port == tcp_port:
        listen_port = free_tcp_port()
    rc = main(["robot", "--endpoint", f"naoqi://127.0.0.1:{tcp_port}", "--seconds", "1",
               "--listen", loopback_endpoint(listen_port)])
    err = capsys.readouterr().err
    assert rc == 3, err
    assert "cannot reach NAOqi" in err and "Traceback" not in err


def test_robot_names_its_keys_and_refuses_a_name_that_is_not_one_chunk(tcp_port, capsys):
    import threading

    import pytest
    import zenoh

    from robot_side.link.transport import make_config

    endpoint = loopback_endpoint(tcp_port)
    seen: list[str] = []
    daemon = threading.Thread(target=main, args=(["robot", "--endpoint", "standin", "--robot", "nao7", "--seconds",
                                                  "2", "--listen", endpoint],))
    conf = make_config(connect=[endpoint])
    conf.insert_json5("connect/retry", "{period_init_ms: 50, period_max_ms: 200, period_increase_factor: 2}")
    with zenoh.open(conf) as session:
        sub = session.declare_subscriber("mrmc/*/state", lambda s: seen.append(str(s.key_expr)))
        daemon.start()
        daemon.join()
        sub.undeclare()
    assert seen and set(seen) == {"mrmc/nao7/state"}
    with pytest.raises(SystemExit) as exc:
        main(["robot", "--endpoint", "standin", "--robot", "nao/*"])
    assert exc.value.code == 2 and "one key-expression chunk" in capsys.readouterr().err
