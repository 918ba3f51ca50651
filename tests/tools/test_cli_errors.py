"""What a person meets on bad input: the real ``mrmc`` CLI in a subprocess gives a one-line
error and the README's exit code, never a traceback."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from robot_side.link.transport import loopback_endpoint, make_config

_LOG_LINE = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d")


def mrmc(*args: str, cwd: Path, timeout_s: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tools.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout_s, check=False, env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[2])})


def one_error_line(done: subprocess.CompletedProcess, command: str) -> str:
    """The single ``mrmc COMMAND: ...`` line on stderr (argparse's usage lines aside); no traceback."""
    assert "Traceback" not in done.stderr, done.stderr
    lines = [ln for ln in done.stderr.splitlines() if ln.startswith(f"mrmc {command}:")
             or (ln.startswith("mrmc ") and ": error:" in ln)]
    assert len(lines) == 1, done.stderr
    return lines[0]


def test_a_typo_in_endpoint_options_names_the_file_the_key_and_the_allowed_keys(tmp_path):
    cfg = tmp_path / "typo.toml"
    cfg.write_text("[endpoint.options]\nstifness = 1.0\n")
    done = mrmc("robot", "--config", str(cfg), "--seconds", "1", cwd=tmp_path)
    line = one_error_line(done, "robot")
    assert done.returncode == 2
    assert str(cfg) in line and "[endpoint.options]" in line and "'stifness'" in line
    assert "allowed keys: seed, uncertainty" in line


def test_naoqi_options_on_the_sim_endpoint_are_refused_saying_whose_they_are(tmp_path):
    cfg = tmp_path / "nao.toml"
    cfg.write_text('[endpoint.options]\nmode = "dcm"\n')
    done = mrmc("robot", "--config", str(cfg), "--endpoint", "sim", "--seconds", "1", cwd=tmp_path)
    line = one_error_line(done, "robot")
    assert done.returncode == 2
    assert "'mode' is an option of naoqi" in line and "for endpoint 'sim'" in line


def test_a_bad_endpoint_option_value_is_a_config_error(tmp_path):
    cfg = tmp_path / "dcmm.toml"
    cfg.write_text('[endpoint]\nurl = "naoqi://127.0.0.1"\n[endpoint.options]\nmode = "dcmm"\n')
    done = mrmc("robot", "--config", str(cfg), "--seconds", "1", cwd=tmp_path)
    line = one_error_line(done, "robot")
    assert done.returncode == 2
    assert str(cfg) in line and "mode = 'dcmm': allowed values are almotion, dcm" in line


@pytest.mark.parametrize("url", ["naoqi://127.0.0.1:99999", "naoqi://127.0.0.1:abc", "naoqi://:9559", "nao"])
def test_a_bad_endpoint_url_shows_the_expected_form(tmp_path, url):
    done = mrmc("robot", "--endpoint", url, "--seconds", "1", cwd=tmp_path)
    line = one_error_line(done, "robot")
    assert done.returncode == 2
    assert "naoqi://HOST[:PORT]" in line and "--endpoint" in line


@pytest.mark.parametrize(("command", "option"), [("robot", "--listen"), ("teleop", "--connect"),
                                                 ("console", "--connect")])
def test_a_zenoh_endpoint_without_protocol_is_a_usage_error_with_the_form(tmp_path, command, option):
    extra = ["--device", "keyboard"] if command == "teleop" else []
    done = mrmc(command, *extra, option, "127.0.0.1:7447", "--seconds", "1", cwd=tmp_path)
    line = one_error_line(done, command)
    assert done.returncode == 2
    assert "PROTOCOL/HOST:PORT" in line and "did you mean tcp/127.0.0.1:7447" in line


def test_a_zenoh_endpoint_in_the_config_is_checked_on_load(tmp_path):
    cfg = tmp_path / "zenoh.toml"
    cfg.write_text('[zenoh]\nlisten = ["tcp/127.0.0.1"]\n')
    done = mrmc("robot", "--config", str(cfg), "--endpoint", "standin", "--seconds", "1", cwd=tmp_path)
    line = one_error_line(done, "robot")
    assert done.returncode == 2
    assert str(cfg) in line and "[zenoh] listen" in line and "has no port" in line


def test_a_port_in_use_is_one_line_before_anything_says_listening(tmp_path, tcp_port):
    endpoint = loopback_endpoint(tcp_port)
    with zenoh.open(make_config(listen=[endpoint])):
        done = mrmc("robot", "--endpoint", "standin", "--listen", endpoint, "--seconds", "1", cwd=tmp_path)
    line = one_error_line(done, "robot")
    assert done.returncode == 2
    assert f"cannot listen on {endpoint}: the address is already in use" in line
    assert "listening" not in done.stderr.replace(line, "")
    assert "cargo" not in done.stderr


def _write_pickle_policy(path: Path) -> None:
    np.savez(path, meta=np.array([{"format": "mrmc.correction_policy"}], dtype=object))


@pytest.mark.parametrize(("name", "write", "reason"), [
    ("objects.npz", _write_pickle_policy, "it holds Python objects (pickled), which mrmc never loads"),
    ("pickle.npz", lambda p: p.write_bytes(b"\x80\x04\x95\x05\x00\x00\x00\x00\x00\x00\x00}\x94."),
     "it is a Python pickle, which mrmc never loads"),
    ("text.npz", lambda p: p.write_text("not a policy\n"), "it is not an .npz archive"),
])
def test_a_non_policy_file_is_refused_plainly_never_unpickled(tmp_path, name, write, reason):
    path = tmp_path / name
    write(path)
    done = mrmc("robot", "--endpoint", "standin", "--policy", str(path), "--seconds", "1", cwd=tmp_path)
    line = one_error_line(done, "robot")
    assert done.returncode == 2
    assert f"{path}: not a policy file: {reason}" in line
    assert "allow_pickle" not in done.stderr and "unsafely" not in done.stderr


def test_fit_on_a_session_without_corrections_says_so_and_saves_nothing(tmp_path, tcp_port):
    rrd = tmp_path / "idle.rrd"
    ran = mrmc("robot", "--endpoint", "standin", "--seconds", "1", "--record", str(rrd),
               "--listen", loopback_endpoint(tcp_port), cwd=tmp_path)
    assert ran.returncode == 0, ran.stderr
    for method in ("linear", "nf"):
        policy = tmp_path / f"{method}.npz"
        done = mrmc("fit", str(rrd), "--method", method, "-o", str(policy), cwd=tmp_path)
        assert done.returncode == 2 and "Traceback" not in done.stderr
        errors = [ln for ln in done.stderr.splitlines() if ln.startswith("mrmc fit: ")]
        assert len(errors) == 1, done.stderr
        assert f"0 corrections in the session {rrd}" in errors[0]
        assert "--no-select" not in errors[0] and "--window-ticks" not in errors[0]
        assert not policy.exists()


def test_a_policy_run_names_the_policy_and_its_autonomous_ticks(tmp_path, tcp_port):
    from robot_side.mc import save_policy
    from robot_side.walk.policies import hand_tuned_linear

    policy = save_policy(hand_tuned_linear(), tmp_path / "linear.npz", {"tool": "test"})
    done = mrmc("robot", "--endpoint", "standin", "--policy", str(policy), "--seconds", "1",
                "--listen", loopback_endpoint(tcp_port), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    said = [ln for ln in done.stderr.splitlines() if f"policy {policy} (linear_coupling): autonomous ticks" in ln]
    assert len(said) == 1, done.stderr
    assert re.search(r"autonomous ticks \d+ of 50", said[0])


def test_demo_prints_its_summary_on_ctrl_c(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "tools.cli", "demo", "--endpoint", "standin", "--seconds", "60",
                             "--out", str(tmp_path)], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True,
                            env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[2])})
    try:
        deadline = time.monotonic() + 60.0
        rrd = tmp_path / "demo.rrd"
        while not (rrd.exists() and rrd.stat().st_size > 0) and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(1.0)
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the demo and its teleop child
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    ticks = int(re.search(r"^ticks\s+(\d+)", out, re.MULTILINE).group(1))
    assert 0 < ticks < 3000
    assert "interrupted      by Ctrl-C" in out and f"recording        {tmp_path / 'demo.rrd'}" in out


@pytest.mark.parametrize("args, prog", [
    (("review", "bad/missing.rrd"), "mrmc review"),
    (("export", "bad/missing.rrd", "--format", "parquet", "-o", "tables"), "mrmc export"),
    (("fit", "bad/missing.rrd", "--method", "nf", "-o", "p.npz"), "mrmc fit"),
    (("body", "check", "bad/missing.rrd"), "mrmc body check"),
    (("log", "repair", "bad/missing.rrd", "fixed.rrd"), "mrmc log repair"),
])
def test_one_error_style_what_then_why_no_timestamp_no_repr(tmp_path, args, prog):
    # Before: "2026-... mrmc.review ERROR: [Errno 2] No such file or directory: 'bad/missing.rrd'".
    done = mrmc(*args, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip() == f"{prog}: bad/missing.rrd: no such file or directory"


def test_with_v_the_log_lines_have_their_time_and_logger_back(tmp_path):
    done = mrmc("-v", "review", "bad/missing.rrd", cwd=tmp_path)
    assert done.returncode == 2 and _LOG_LINE.match(done.stderr) and " ERROR: " in done.stderr


def test_teleop_with_nothing_to_connect_to_is_one_line_without_rust_reprs(tmp_path, tcp_port):
    done = mrmc("teleop", "--device", "scripted", "--mode", "client", "--connect", loopback_endpoint(tcp_port),
                "--seconds", "1", "--view", "none", cwd=tmp_path)
    assert done.returncode == 3
    line = one_error_line(done, "teleop")
    assert line == (f"mrmc teleop: cannot open the Zenoh session: nothing answers on {loopback_endpoint(tcp_port)} "
                    "(is the robot daemon or router running?)"), done.stderr


@pytest.mark.parametrize("args, prog", [(("demo",), "mrmc demo"), (("body", "check", "x.rrd"), "mrmc body check"),
                                        (("log", "repair", "a", "b"), "mrmc log repair"),
                                        (("teleop", "--device", "scripted"), "mrmc teleop")])
def test_a_bad_option_shows_the_subcommands_own_usage(tmp_path, args, prog):
    # Before: `mrmc demo --bogus` printed the top level's usage ("usage: mrmc [-h] [-v] COMMAND ...").
    done = mrmc(*args, "--bogus", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.startswith(f"usage: {prog} "), done.stderr
    assert done.stderr.strip().endswith(f"{prog}: error: unrecognized arguments: --bogus"), done.stderr


def test_a_summary_without_ground_truth_says_why_its_distance_is_unknown(tmp_path, tcp_port):
    # Before: "distance n/a m" (a NAOqi endpoint has no ground truth). The stand-in has one, so
    # its real summary is given none to read the line a real Nao gets.
    import dataclasses

    from robot_side.config import EndpointConfig, ZenohConfig, load_config
    from robot_side.daemon import run_daemon

    cfg = load_config()
    cfg = dataclasses.replace(cfg, endpoint=EndpointConfig(url="standin"), zenoh=ZenohConfig(
        cfg.zenoh.prefix, cfg.zenoh.robot, (loopback_endpoint(tcp_port),), ()))
    summary = run_daemon(cfg, seconds=0.2)
    assert summary.distance_text.endswith(" m")
    assert dataclasses.replace(summary, distance_m=None).distance_text == "unknown (no ground truth on this endpoint)"
    assert summary.rejected_text == "0"
    assert dataclasses.replace(summary, rejected=5, rejected_by_reason={"late": 2, "space": 3}).rejected_text == \
        "5 (space 3, late 2)"
