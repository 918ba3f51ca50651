"""Daemon config: defaults load; errors name the file, the key and the allowed range."""

import dataclasses
import re
import tomllib

import pytest

from robot_side.config import (
    _SECTION_TYPES,
    ConfigError,
    DaemonConfig,
    config_from_dict,
    default_config_path,
    load_config,
)
from robot_side.daemon import RobotDaemon


def _write(tmp_path, text, name="robot.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def documented_defaults(text: str) -> dict[str, dict[str, object]]:
    """The shipped file's commented-out ``# key = value`` lines, by ``[section]``, as TOML values."""
    sections: dict[str, dict[str, object]] = {}
    section = None
    for line in text.splitlines():
        if header := re.fullmatch(r"\[([a-z_.]+)\]", line):
            section = header.group(1)
            sections.setdefault(section, {})
        elif entry := re.fullmatch(r"# ([a-z_][a-z0-9_]*) = (.+)", line):
            assert section is not None, line
            sections[section][entry.group(1)] = tomllib.loads(f"v = {entry.group(2)}")["v"]
    return sections


def test_the_shipped_file_documents_every_key_at_the_dataclasses_default():
    """The defaults are written once (the dataclasses); the shipped file shows each, commented out."""
    text = default_config_path().read_text()
    assert tomllib.loads(text) == {name: {} for name in _SECTION_TYPES} | {"endpoint": {"options": {}}}
    documented = documented_defaults(text)
    options = documented.pop("endpoint.options")
    assert options == {}  # a table per endpoint: its keys are the endpoint class's own
    assert set(documented) == set(_SECTION_TYPES)
    for name, cls in _SECTION_TYPES.items():
        keys = {f.name for f in dataclasses.fields(cls)} - {"options"}
        assert set(documented[name]) == keys, (f"[{name}] undocumented: {sorted(keys - set(documented[name]))}, "
                                               f"not a key: {sorted(set(documented[name]) - keys)}")
    # The documented values, loaded as a file, are the built-in defaults, key for key.
    config = config_from_dict(documented, source=str(default_config_path()))
    for name in _SECTION_TYPES:
        for f in dataclasses.fields(getattr(config, name)):
            shipped, built_in = getattr(getattr(config, name), f.name), getattr(getattr(DaemonConfig(), name), f.name)
            assert shipped == built_in and type(shipped) is type(built_in), (
                f"[{name}] {f.name}: the shipped file says {shipped!r}, the dataclass {built_in!r}")
    # It is a file like any other: given as --config it changes nothing.
    assert dataclasses.replace(load_config(default_config_path()), source="x") == dataclasses.replace(
        DaemonConfig(), source="x")


def test_defaults_come_from_the_dataclasses():
    loaded = load_config()
    assert loaded == DaemonConfig()
    assert loaded.loop.rate_hz == 50.0 and loaded.intake.staleness_timeout_ms == 100.0
    assert loaded.zenoh.listen == ("tcp/127.0.0.1:7447",)


def test_overlay_sets_a_subset_and_options_table(tmp_path):
    path = _write(tmp_path, '[correction]\nevery_n_ticks = 4\n[endpoint]\nurl = "standin"\n'
                            '[endpoint.options]\ntilt_gain = 0.25\n')
    config = load_config(path)
    assert config.correction.every_n_ticks == 4
    assert dict(config.endpoint.options) == {"tilt_gain": 0.25}
    assert config.safety.fall_angle_rad == 0.7  # untouched default
    assert config.source == str(path)


@pytest.mark.parametrize(
    "text, key, allowed",
    [
        ("[loop]\nrate_hz = 5000.0\n", "[loop] rate_hz", "1.0 .. 1000.0"),
        ("[intake]\nstaleness_timeout_ms = 0\n", "[intake] staleness_timeout_ms", "1.0 .. 10000.0"),
        ("[safety]\nfall_angle_rad = 3.0\n", "[safety] fall_angle_rad", "0.05 .. 1.57"),
        ("[correction]\nevery_n_ticks = 0\n", "[correction] every_n_ticks", "1 .. 100000"),
        ("[correction]\nspace = \"polar\"\n", "[correction] space", "joint"),
        ("[endpoint]\nurl = \"mars\"\n", "[endpoint] url", "standin"),
        ("[intake]\nrequire_deadman = 1\n", "[intake] require_deadman", "true or false"),
        ("[correction]\napply_every_m_ticks = 1.5\n", "[correction] every_n_ticks", "integer"),  # the old key
        ("[zenoh]\nlisten = \"tcp/127.0.0.1:1\"\n", "[zenoh] listen", "list of strings"),
    ],
)
def test_bad_values_name_file_key_and_range(tmp_path, text, key, allowed):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert str(path) in msg and key in msg and allowed in msg


def test_unknown_key_and_section_rejected(tmp_path):
    with pytest.raises(ConfigError, match=r"robot\.toml: \[safety\] unknown key 'max_speed'"):
        load_config(_write(tmp_path, "[safety]\nmax_speed = 1.0\n"))
    with pytest.raises(ConfigError, match=r"unknown section \[gui\]"):
        load_config(_write(tmp_path, "[gui]\nx = 1\n"))


def test_invalid_toml_and_missing_file_name_the_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(_write(tmp_path, "[loop\n"))
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "absent.toml")


def test_staleness_within_three_periods_rejected(tmp_path):
    # Two periods are the promise's tick quantisation; a sample needs at least one more to be used.
    with pytest.raises(ConfigError, match=r"\[intake\] staleness_timeout_ms = 60.0.*three control periods"):
        load_config(_write(tmp_path, "[intake]\nstaleness_timeout_ms = 60.0\n"))
    assert load_config(_write(tmp_path, "[intake]\nstaleness_timeout_ms = 61.0\n")).intake.staleness_timeout_ms == 61.0


def test_guard_timeout_within_two_periods_rejected(tmp_path):
    with pytest.raises(ConfigError, match=r"\[guard\] heartbeat_timeout_ms = 40.0.*two control periods"):
        load_config(_write(tmp_path, "[guard]\nheartbeat_timeout_ms = 40.0\n"))


def test_relative_cycle_path_resolves_against_the_file(tmp_path):
    config = load_config(_write(tmp_path, '[walk]\ncycle = "cycles/mine.npz"\n'))
    assert config.walk.cycle == str(tmp_path / "cycles" / "mine.npz")


def test_n_beyond_the_cycle_length_rejected(tmp_path):
    config = load_config(_write(tmp_path, '[walk]\ncycle = "standing"\n[correction]\nevery_n_ticks = 60\n'))
    with pytest.raises(ConfigError, match=r"every_n_ticks = 60: allowed range is 1 \.\. 52"):
        RobotDaemon(config)


def test_the_old_name_of_the_correction_interval_still_loads(tmp_path):
    config = load_config(_write(tmp_path, '[correction]\napply_every_m_ticks = 3\n'))
    assert config.correction.every_n_ticks == 3


def test_zenoh_mode_and_config_file_are_validated(tmp_path):
    import zenoh as _zenoh

    from robot_side.link.transport import session_config

    bad = tmp_path / "bad.toml"
    bad.write_text('[zenoh]\nmode = "router"\n')
    with pytest.raises(ConfigError, match=r"\[zenoh\] mode = 'router': allowed values are peer, client"):
        load_config(bad)
    missing = tmp_path / "missing.toml"
    missing.write_text('[zenoh]\nconfig_file = "nowhere.json5"\n')
    with pytest.raises(ConfigError, match=r"\[zenoh\] config_file = 'nowhere.json5': no such file"):
        load_config(missing)
    # A relative config_file resolves against the TOML file; the file then is the session's config.
    (tmp_path / "z.json5").write_text('{mode: "client", connect: {endpoints: ["tcp/127.0.0.1:1"]}}')
    good = tmp_path / "good.toml"
    good.write_text('[zenoh]\nconfig_file = "z.json5"\n')
    cfg = load_config(good)
    assert cfg.zenoh.config_file == str((tmp_path / "z.json5").resolve())
    conf = session_config(cfg.zenoh)
    assert isinstance(conf, _zenoh.Config)
    assert conf.get_json("mode") == '"client"' and conf.get_json("connect/endpoints") == '["tcp/127.0.0.1:1"]'
    # mrmc robot --listen still replaces the file's listen endpoints.
    assert session_config(cfg.zenoh, listen=["tcp/127.0.0.1:9"]).get_json("listen/endpoints") == '["tcp/127.0.0.1:9"]'
