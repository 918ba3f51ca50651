"""A-OPI advice operators on a walk cycle, and the ``mrmc walk advise`` command."""

import json

import numpy as np
import pytest

from robot_side.nao_model.body import JOINT_INDEX
from robot_side.walk.advice import (
    OPERATOR_CODES,
    ChangeArms,
    ChangeFeetDistance,
    ScaleSwing,
    feet_distance_m,
    hip_roll_amplitude_rad,
    operator_from_command,
)
from robot_side.walk.cycle import load_cycle, standing_cycle
from robot_side.walk.task_space import feet_positions, foot_rotation, leg_indices
from tools.cli import main as mrmc


@pytest.fixture
def cycle():
    c = standing_cycle(sway_rad=0.06)
    q = np.array(c.commands_rad)
    # A non-zero mean hip roll (a stance width) that ScaleSwing must keep.
    q[:, JOINT_INDEX["LHipRoll"]] += 0.02
    q[:, JOINT_INDEX["LAnkleRoll"]] -= 0.02
    return c.with_commands(q, {"operator": "test-setup", "args": {}, "time": "now"})


def test_scale_swing_halves_the_hip_roll_amplitude_about_its_mean(cycle):
    out = ScaleSwing(0.5).apply(cycle)
    before, after = hip_roll_amplitude_rad(cycle), hip_roll_amplitude_rad(out)
    for side in "LR":
        assert after[side] == pytest.approx(0.5 * before[side], rel=1e-9)
        j = JOINT_INDEX[f"{side}HipRoll"]
        assert out.commands_rad[:, j].mean() == pytest.approx(cycle.commands_rad[:, j].mean(), abs=1e-12)
        # Ankle roll follows (eq. 4.1 logic): hip + ankle roll is unchanged, feet stay parallel.
        a = JOINT_INDEX[f"{side}AnkleRoll"]
        np.testing.assert_allclose(out.commands_rad[:, j] + out.commands_rad[:, a],
                                   cycle.commands_rad[:, j] + cycle.commands_rad[:, a], atol=1e-12)
    assert out.provenance["advice"][-1]["operator"] == "ScaleSwing"
    assert out.provenance["advice"][-1]["args"] == {"k": 0.5}
    with pytest.raises(ValueError):
        ScaleSwing(2.5)


def test_change_feet_distance_moves_the_feet_apart_by_d(cycle):
    out = ChangeFeetDistance(20.0).apply(cycle)
    assert feet_distance_m(out) - feet_distance_m(cycle) == pytest.approx(0.020, abs=1e-9)
    for row_in, row_out in zip(cycle.commands_rad[::13], out.commands_rad[::13]):
        (l0, r0), (l1, r1) = feet_positions(row_in), feet_positions(row_out)
        np.testing.assert_allclose(l1 - l0, [0.0, 0.010, 0.0], atol=1e-12)
        np.testing.assert_allclose(r1 - r0, [0.0, -0.010, 0.0], atol=1e-12)
        for side in "LR":
            # The sole keeps its plane (its normal), as ChangeFeetDistance must not tilt the feet.
            np.testing.assert_allclose(foot_rotation(row_out[list(leg_indices(side))])[:, 2],
                                       foot_rotation(row_in[list(leg_indices(side))])[:, 2], atol=1e-12)
    assert out.provenance["advice"][-1] == {**out.provenance["advice"][-1], "operator": "ChangeFeetDistance",
                                            "args": {"d_mm": 20.0}}


def test_change_arms_changes_shoulder_roll_by_angle(cycle):
    out = ChangeArms(0.1).apply(cycle)
    dl = out.commands_rad[:, JOINT_INDEX["LShoulderRoll"]] - cycle.commands_rad[:, JOINT_INDEX["LShoulderRoll"]]
    dr = out.commands_rad[:, JOINT_INDEX["RShoulderRoll"]] - cycle.commands_rad[:, JOINT_INDEX["RShoulderRoll"]]
    np.testing.assert_allclose(dl, 0.1, atol=1e-12)
    np.testing.assert_allclose(dr, -0.1, atol=1e-12)
    others = [i for i in range(26) if i not in (JOINT_INDEX["LShoulderRoll"], JOINT_INDEX["RShoulderRoll"])]
    np.testing.assert_array_equal(out.commands_rad[:, others], cycle.commands_rad[:, others])
    assert out.provenance["advice"][-1]["args"] == {"angle_rad": 0.1}


def test_every_wire_advice_code_is_the_operator_of_that_name():
    from robot_side.link.wire import ADVICE_OPERATORS, AdviceStep

    for code, name in enumerate(ADVICE_OPERATORS):
        op = operator_from_command(*AdviceStep(name, 0.1 if name == "ChangeArms" else 1.0).command_fields())
        assert op.name == name and OPERATOR_CODES[code].name == name
    with pytest.raises(ValueError, match="allowed"):
        AdviceStep("Unknown", 1.0)


def test_cli_writes_a_cycle_that_records_its_advice(cycle, tmp_path, capsys):
    src = cycle.save(tmp_path / "in.npz")
    dst = tmp_path / "out.npz"
    rc = mrmc(["walk", "advise", "--cycle", str(src), "--scale-swing", "0.5", "--change-feet-distance", "10",
               "--change-arms", "0.05", "-o", str(dst), "--json"])
    assert rc == 0
    result = json.loads(capsys.readouterr().out)
    assert [a["operator"] for a in result["advice"]] == ["ScaleSwing", "ChangeFeetDistance", "ChangeArms"]
    saved = load_cycle(dst)
    history = [a["operator"] for a in saved.provenance["advice"]]
    assert history == ["test-setup", "ScaleSwing", "ChangeFeetDistance", "ChangeArms"]
    # ScaleSwing ran first and moves the feet a little too; the 10 mm dominate.
    assert result["feet_distance_m"]["after"] - result["feet_distance_m"]["before"] == pytest.approx(0.010, abs=1e-4)
    assert mrmc(["walk", "advise", "--cycle", str(src), "-o", str(dst)]) == 2  # no operator given
    assert mrmc(["walk", "advise", "--cycle", str(src), "--scale-swing", "2.5", "-o", str(dst)]) == 2


def test_cli_finds_the_shipped_cycle_by_name_or_package_path_from_any_folder(tmp_path, monkeypatch, capsys):
    from robot_side.walk.cycle import default_cycle_path

    monkeypatch.chdir(tmp_path)  # not the repository root
    for name in ("default", "robot_side/walk/default_cycle.npz"):
        dst = tmp_path / "advised.npz"
        assert mrmc(["walk", "advise", "--cycle", name, "--scale-swing", "0.9", "-o", str(dst), "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["input"] == str(default_cycle_path())
        assert load_cycle(dst).provenance["advice"][-1]["operator"] == "ScaleSwing"
    (tmp_path / "robot_side").mkdir()  # a path that exists from here wins over the package's
    assert mrmc(["walk", "advise", "--cycle", "robot_side", "--scale-swing", "0.9", "-o", str(dst)]) == 2
