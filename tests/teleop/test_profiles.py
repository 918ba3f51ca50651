import re
from pathlib import Path

import pytest

from robot_side.link.wire import MAX_CORRECTION_ABS, CorrectionSpace
from teleop.conditioning import SIGNAL_NAMES
from teleop.profiles import (
    DEFAULT_PROFILES,
    PROFILE_DIR,
    ProfileError,
    available_profiles,
    load_profile,
)

SHIPPED = ("wiimote_nunchuk_joint", "gamepad_joint", "gamepad_task", "keyboard_joint", "scripted_joint")

GOOD = """
device = "gamepad"
space = "joint"
[deadman]
button = 5
[signals.C_roll_left]
source = "axis:0"
[signals.C_pitch_left]
source = "axis:1"
[signals.C_roll_right]
source = "axis:3"
[signals.C_pitch_right]
source = "axis:4"
scale = 0.1
"""


def test_every_shipped_profile_loads_and_is_within_the_wire_limits():
    assert set(SHIPPED) <= set(available_profiles())
    assert set(DEFAULT_PROFILES.values()) <= set(available_profiles())
    for name in available_profiles():
        p = load_profile(name)
        assert p.name == name
        assert tuple(s.name for s in p.signals) == SIGNAL_NAMES[p.space]
        assert all(0 < s.clamp <= MAX_CORRECTION_ABS for s in p.signals)
        assert p.deadman.required


def test_thesis_profile_is_four_orientation_signals_gamma_01():
    p = load_profile("wiimote_nunchuk_joint")
    assert p.space is CorrectionSpace.JOINT
    assert [str(s.source) for s in p.signals] == [
        "orientation:nunchuk.roll", "orientation:nunchuk.pitch",
        "orientation:wiimote.roll", "orientation:wiimote.pitch"]
    assert all(s.scale == 0.1 for s in p.signals)
    assert load_profile("gamepad_task").space is CorrectionSpace.TASK


def test_profile_by_file(tmp_path: Path):
    f = tmp_path / "mine.toml"
    f.write_text(GOOD)
    p = load_profile(str(f))
    assert p.name == "mine" and p.deadman.button == 5 and p.signals[3].scale == 0.1


@pytest.mark.parametrize(
    "edit, key, allowed",
    [
        (lambda s: "colour = 1\n" + s, "colour", "['name'"),
        (lambda s: s.replace('space = "joint"', 'space = "cartesian"'), "space", "'joint', 'task'"),
        (lambda s: s.replace('device = "gamepad"', 'device = "theremin"'), "device", "'gamepad'"),
        (lambda s: s.replace('source = "axis:4"', 'source = "slider:4"'), "signals.C_pitch_right.source", "axis:<index>"),
        (lambda s: s.replace("[signals.C_roll_left]", "[signals.C_yaw_left]"), "signals.C_yaw_left", "'C_roll_left'"),
        (lambda s: s.replace('space = "joint"', 'space = "task"'), "signals.C_roll_left", "'C_x_left'"),
    ],
)
def test_bad_profiles_name_file_key_and_allowed(tmp_path: Path, edit, key, allowed):
    f = tmp_path / "bad.toml"
    f.write_text(edit(GOOD))
    with pytest.raises(ProfileError) as info:
        load_profile(f)
    msg = str(info.value)
    assert str(f) in msg
    assert f": {key}:" in msg
    assert "allowed" in msg and allowed in msg, msg


# A table's values are checked by the fields' own ranges, in the words of every config's errors.
@pytest.mark.parametrize(
    "edit, error",
    [
        (lambda s: s.replace("scale = 0.1", "scale = 1000.0"),
         "[signals.C_pitch_right] scale = 1000.0: allowed range is -100.0 .. 100.0"),
        (lambda s: s.replace("scale = 0.1", "scale = true"), "[signals.C_pitch_right] scale = True: must be a number"),
        (lambda s: s.replace("scale = 0.1", "clamp = 3.0"),
         f"[signals.C_pitch_right] clamp = 3.0: allowed range is 0.0 (excluded) .. {MAX_CORRECTION_ABS}"),
        (lambda s: s.replace("scale = 0.1", "lowpass_hz = -1"),
         "[signals.C_pitch_right] lowpass_hz = -1.0: allowed range is 0.0 .. 500.0"),
        (lambda s: s.replace("scale = 0.1", "gain = 2"),
         "[signals.C_pitch_right] unknown key 'gain'; allowed keys: scale, offset, deadzone, invert, clamp, "
         "lowpass_hz"),
        (lambda s: s.replace("scale = 0.1", "name = \"C_roll_left\""), "[signals.C_pitch_right] unknown key 'name'"),
        (lambda s: s.replace("button = 5", "button = 40"), "[deadman] button = 40: allowed range is 0 .. 31"),
        (lambda s: s.replace("button = 5", "required = 1"), "[deadman] required = 1: must be true or false"),
        (lambda s: s + "[stop]\nbutton = -1\n", "[stop] button = -1: allowed range is 0 .. 31"),
        (lambda s: s + "[stop]\nbuton = 1\n", "[stop] unknown key 'buton'; allowed keys: button"),
    ],
)
def test_a_bad_value_in_a_table_names_the_file_the_table_the_key_and_the_range(tmp_path: Path, edit, error):
    f = tmp_path / "bad.toml"
    f.write_text(edit(GOOD))
    with pytest.raises(ProfileError) as info:
        load_profile(f)
    msg = str(info.value)
    assert msg.startswith(f"{f}: {error}"), msg
    assert "\n" not in msg


def test_the_stop_button_is_not_the_deadman(tmp_path: Path):
    f = tmp_path / "bad.toml"
    f.write_text(GOOD + "[stop]\nbutton = 5\n")
    with pytest.raises(ProfileError, match=r"bad\.toml: stop\.button: 5 is the deadman button; allowed: another"):
        load_profile(f)
    f.write_text(GOOD + "[stop]\nbutton = 1\n")
    assert load_profile(f).stop_button == 1 and load_profile(tmp_path / "bad.toml").deadman.button == 5


def test_a_file_that_is_not_toml_or_cannot_be_read_is_named(tmp_path: Path):
    f = tmp_path / "bad.toml"
    f.write_text(GOOD.replace("[deadman]", "[deadman"))
    with pytest.raises(ProfileError, match=rf"^{re.escape(str(f))}: not valid TOML \("):
        load_profile(f)
    with pytest.raises(ProfileError, match=rf"^{re.escape(str(tmp_path))}: cannot read config"):
        load_profile(tmp_path)  # a directory
    with pytest.raises(ProfileError, match=r"absent\.toml: --profile: file not found; allowed: an existing \.toml"):
        load_profile(tmp_path / "absent.toml")


def test_unknown_profile_name_lists_the_shipped_ones():
    with pytest.raises(ProfileError, match="gamepad_joint"):
        load_profile("no_such_profile")


def test_a_profile_with_the_old_task_space_names_loads_under_todays(tmp_path: Path):
    """Task-space profiles once said x_left .. y_right (robot_side.link.vocabulary.OLD_SIGNAL_NAMES)."""
    from robot_side.link.vocabulary import OLD_SIGNAL_NAMES, TASK_SIGNAL_NAMES

    shipped = (PROFILE_DIR / "gamepad_task.toml").read_text()
    old = shipped
    for old_name, name in OLD_SIGNAL_NAMES.items():
        old = old.replace(f"[signals.{name}]", f"[signals.{old_name}]")
    assert "[signals.x_left]" in old
    f = tmp_path / "old_task.toml"
    f.write_text(old)
    then, now = load_profile(f), load_profile("gamepad_task")
    assert tuple(s.name for s in then.signals) == TASK_SIGNAL_NAMES
    assert then.signals == now.signals
    both = tmp_path / "both.toml"
    both.write_text(old + '\n[signals.C_x_left]\nsource = "zero"\n')
    with pytest.raises(ProfileError, match="signals.C_x_left: names the same signal as signals.x_left"):
        load_profile(both)
