"""`mrmc robot` exit codes and its one JSON object, called in-process."""

import json

from robot_side.transport import loopback_endpoint
from tools.cli import main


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
