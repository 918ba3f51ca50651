"""robot_side.recording.allocator: the recording asks Rerun's mimalloc to purge freed memory at once,
and mimalloc itself reports the option it read (MIMALLOC_VERBOSE), in a fresh daemon process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from robot_side.recording import allocator as native_allocator
from robot_side.config import ConfigError, load_config


def _robot(tmp_path, env_extra: dict[str, str], config_text: str | None = None) -> tuple[dict, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("MIMALLOC_")}
    env.update(env_extra, MIMALLOC_VERBOSE="1")
    args = [sys.executable, "-m", "tools.cli", "robot", "--endpoint", "standin", "--seconds", "0.5",
            "--record", str(tmp_path / "s.rrd"), "--listen", "tcp/127.0.0.1:0", "--json"]
    if config_text is not None:
        (tmp_path / "c.toml").write_text(config_text)
        args += ["--config", str(tmp_path / "c.toml")]
    done = subprocess.run(args, capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1]), done.stderr


def _mimalloc_purge_delay(stderr: str) -> int:
    lines = [ln for ln in stderr.splitlines() if "option 'purge_delay':" in ln]
    assert lines, "mimalloc printed no options (MIMALLOC_VERBOSE)"
    return int(lines[0].rsplit(":", 1)[1])


def test_the_daemon_sets_mimallocs_purge_delay_before_rerun_loads(tmp_path):
    summary, stderr = _robot(tmp_path, {})
    assert summary["recording_sender"]["native_allocator"] == {"purge_delay_ms": 0, "source": "config"}
    assert _mimalloc_purge_delay(stderr) == 0  # mimalloc read it (its own default here is 1000)


def test_the_environment_wins_and_minus_one_leaves_mimallocs_default(tmp_path):
    summary, stderr = _robot(tmp_path, {"MIMALLOC_PURGE_DELAY": "250"})
    assert summary["recording_sender"]["native_allocator"] == {"purge_delay_ms": 250, "source": "environment"}
    assert _mimalloc_purge_delay(stderr) == 250
    summary, stderr = _robot(tmp_path, {}, "[log]\nallocator_purge_delay_ms = -1\n")
    assert summary["recording_sender"]["native_allocator"] == {"purge_delay_ms": None, "source": "default"}
    assert _mimalloc_purge_delay(stderr) != 0


def test_too_late_once_rerun_is_loaded(tmp_path):
    code = textwrap.dedent("""
        import json, os
        import rerun  # loaded first: the option can no longer reach mimalloc
        from robot_side.recording.allocator import set_purge_delay
        print(json.dumps([set_purge_delay(0), "MIMALLOC_PURGE_DELAY" in os.environ]))
    """)
    env = {k: v for k, v in os.environ.items() if not k.startswith("MIMALLOC_")}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert done.returncode == 0, done.stderr
    effect, env_set = json.loads(done.stdout.strip().splitlines()[-1])
    assert effect == {"purge_delay_ms": None, "source": "too late"} and env_set is False
    assert "not applied" in done.stderr


def test_a_non_integer_environment_value_is_reported_as_unknown(monkeypatch):
    monkeypatch.setenv(native_allocator.PURGE_DELAY_ENV, "soon")
    assert native_allocator.set_purge_delay(0) == {"purge_delay_ms": None, "source": "environment"}


def test_the_config_key_is_range_checked(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[log]\nallocator_purge_delay_ms = -5\n")
    with pytest.raises(ConfigError, match="allocator_purge_delay_ms"):
        load_config(bad)
