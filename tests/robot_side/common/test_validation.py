"""One validation pattern for config dataclasses: a wrong key or an out-of-range value is one
error naming the file, the [section] key and what is allowed; in code, the class and the key."""

import dataclasses
import re

import pytest

from robot_side.config import CorrectionConfig, IntakeConfig
from robot_side.tasks.dribble.model import DribbleModel
from teleop.teachers.dribble_teacher import TeacherConfig as DribbleTeacherConfig
from robot_side.tasks.obstacle.behaviour import TrialConfig
from teleop.teachers.obstacle_teacher import TeacherConfig as ObstacleTeacherConfig
from robot_side.common.validation import ConfigError, load_section, load_toml_section
from teleop.devices.gamepad.configuration_gamepad import GamepadConfig
from teleop.devices.orientation.configuration_orientation import OrientationConfig
from sim_bridge.walk_engine.footsteps import GaitParams
from teleop.conditioning import DeadmanConfig
from teleop.devices.scripted.configuration_scripted import ScriptedConfig
from teleop.teachers.walk_teacher import WalkTeacherConfig

# Every config that uses the pattern, with one key, a value outside its range and the range text.
CASES = [
    (TrialConfig, "time_limit_s", 0.0, "0.0 (excluded) .. inf"),
    (TrialConfig, "max_decisions", 0, "1 .. inf"),
    (ObstacleTeacherConfig, "accept_fraction", 1.5, "0.0 (excluded) .. 1.0"),
    (ObstacleTeacherConfig, "mistake_rate", -0.1, "0.0 .. 1.0"),
    (DribbleTeacherConfig, "spurious_rate", 2.0, "0.0 .. 1.0"),
    (DribbleModel, "gamma", 1.01, "0.0 .. 1.0"),
    (IntakeConfig, "max_senders", 0, "1 .. 4096"),
    (ScriptedConfig, "frequency_hz", 0.0, "0.0 (excluded) .. inf"),
    (ScriptedConfig, "amplitude", 1.5, "0.0 .. 1.0"),
    (GamepadConfig, "index", -1, "0 .. inf"),
    (OrientationConfig, "cutoff_hz", 0.0, "0.0 (excluded) .. inf"),
    (WalkTeacherConfig, "release_fraction", 0.0, "0.0 (excluded) .. 1.0"),
    (WalkTeacherConfig, "reaction_delay_s", -0.1, "0.0 .. inf"),
    (GaitParams, "stand_ticks", -1, "0 .. inf"),
    (DeadmanConfig, "button", 32, "0 .. 31"),
]


@pytest.mark.parametrize(("cls", "key", "bad", "allowed"), CASES)
def test_an_out_of_range_value_in_a_file_names_the_file_the_key_and_the_range(tmp_path, cls, key, bad, allowed):
    f = tmp_path / "task.toml"
    f.write_text(f"[trial]\n{key} = {bad!r}\n")
    with pytest.raises(ConfigError) as exc:
        load_toml_section(cls, f, "trial")
    msg = str(exc.value)
    assert msg.startswith(f"{f}: [trial] {key} = ") and f"allowed range is {allowed}" in msg
    assert "\n" not in msg


# The daemon's sections are built only by its loader; the task configs are also built in code.
@pytest.mark.parametrize(("cls", "key", "bad", "allowed"), [c for c in CASES if c[0] is not IntakeConfig])
def test_the_same_check_runs_on_a_config_built_in_code(cls, key, bad, allowed):
    with pytest.raises(ConfigError, match=rf"^{cls.__name__}: {key} = .*allowed range is {re.escape(allowed)}"):
        cls(**{key: bad})
    cls()  # the defaults are inside their ranges


def test_a_wrong_key_names_the_file_and_the_keys_allowed(tmp_path):
    f = tmp_path / "task.toml"
    f.write_text("[teacher]\nmistake_rat = 0.1\n")
    with pytest.raises(ConfigError) as exc:
        load_toml_section(ObstacleTeacherConfig, f, "teacher")
    assert str(exc.value).startswith(f"{f}: [teacher] unknown key 'mistake_rat'; allowed keys: accept_fraction,")


def test_a_good_file_loads_with_the_types_of_the_fields(tmp_path):
    f = tmp_path / "task.toml"
    f.write_text("[teacher]\nmistake_rate = 0\nspurious_rate = 0.25\n[trial]\nmax_decisions = 7\n")
    t = load_toml_section(DribbleTeacherConfig, f, "teacher")
    assert t == DribbleTeacherConfig(mistake_rate=0.0, spurious_rate=0.25) and isinstance(t.mistake_rate, float)
    assert load_toml_section(TrialConfig, f, "trial") == TrialConfig(max_decisions=7)
    with pytest.raises(ConfigError, match=r"\[trial\] max_decisions = 7.5: must be an integer"):
        load_section(TrialConfig, {"max_decisions": 7.5}, source="x.toml", section="trial")
    with pytest.raises(ConfigError, match=r"x.toml: \[trial\] scan_time_s = 'long': must be a number"):
        load_section(TrialConfig, {"scan_time_s": "long"}, source="x.toml", section="trial")


def test_a_choice_outside_its_values_names_them(tmp_path):
    f = tmp_path / "teacher.toml"
    f.write_text('[scripted]\nscript = "wobble"\n')
    with pytest.raises(ConfigError, match=r"\[scripted\] script = 'wobble': allowed values are balance, sine, step, idle"):
        load_toml_section(ScriptedConfig, f, "scripted")
    with pytest.raises(ConfigError, match=r"^ScriptedConfig: script = 'wobble'"):
        ScriptedConfig(script="wobble")


def test_a_key_renamed_since_still_loads_and_both_names_at_once_are_refused():
    renamed = {"apply_every_m_ticks": "every_n_ticks"}
    loaded = load_section(CorrectionConfig, {"apply_every_m_ticks": 3}, source="x.toml", section="correction",
                          renamed=renamed)
    assert loaded.every_n_ticks == 3
    with pytest.raises(ConfigError, match=r"^x.toml: \[correction\] apply_every_m_ticks is the old name of "
                                          r"every_n_ticks; set only every_n_ticks$"):
        load_section(CorrectionConfig, {"apply_every_m_ticks": 3, "every_n_ticks": 2}, source="x.toml",
                     section="correction", renamed=renamed)


def test_a_field_without_a_default_is_not_a_key_a_file_may_set():
    from teleop.conditioning import SignalConfig, SignalSource

    base = SignalConfig("C_roll_left", SignalSource("zero"))
    assert load_section(SignalConfig, {"scale": 2}, source="p.toml", section="s", base=base).scale == 2.0
    with pytest.raises(ConfigError, match=r"^p.toml: \[s\] unknown key 'name'; allowed keys: scale, "):
        load_section(SignalConfig, {"name": "C_pitch_left"}, source="p.toml", section="s", base=base)


def test_every_ranged_default_is_inside_its_range():
    for cls in {c for c, *_ in CASES}:
        obj = cls()
        for f in dataclasses.fields(obj):
            if "range" in f.metadata and getattr(obj, f.name) is not None:
                lo, hi = f.metadata["range"]
                assert lo is None or getattr(obj, f.name) >= lo
