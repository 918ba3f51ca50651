"""The servo world's sources change the walk as documented (tiny sizes, real PyBullet)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from robot_side.nao_model.body import BODY_JOINT_NAMES, JOINT_INDEX
from sim_bridge.sim_endpoint import SimNaoEndpoint
from sim_bridge.walk_uncertainty import (
    CALIBRATED_JOINTS,
    NO_UNCERTAINTY,
    PUSH_UNCERTAINTY,
    SERVO_UNCERTAINTY,
    STANCE_SAG_UNCERTAINTY,
    resolve_uncertainty,
)

LEGS = [JOINT_INDEX[n] for n in ("LHipPitch", "LKneePitch", "LAnklePitch", "RHipPitch", "RKneePitch", "RAnklePitch")]


def _stand(ep: SimNaoEndpoint, ticks: int) -> np.ndarray:
    errors = []
    for _ in range(ticks):
        ep.command_joints(ep.initial_joint_positions_rad)
        ep.step_tick()
        errors.append(np.abs(ep.true_joint_positions_rad() - ep.last_command_rad())[LEGS])
    return np.mean(errors[-10:], axis=0)


def test_a_warm_robot_sags_more_than_a_cold_one_at_the_same_command():
    world = replace(NO_UNCERTAINTY, stiffness_loss_per_k=0.015, effort_loss_per_k=0.004,
                    heating_rise_at_max_effort_k=0.0001)
    with SimNaoEndpoint(uncertainty=world) as cold:
        cold_sag = _stand(cold, 40)
    with SimNaoEndpoint(uncertainty=world) as warm:
        warm.servos.warmth_k[:] = 40.0  # windings 40 K above ambient from earlier runs
        warm_sag = _stand(warm, 40)
    # Stiffness 60 % down: the loaded knees and ankles sag clearly more.
    assert warm_sag.sum() > 1.5 * cold_sag.sum()
    assert cold_sag.sum() > 0.005


def test_windings_warm_with_load_and_not_without():
    world = replace(NO_UNCERTAINTY, heating_rise_at_max_effort_k=150.0, heating_time_constant_s=5.0,
                    stiffness_loss_per_k=0.01)
    with SimNaoEndpoint(uncertainty=world) as ep:
        knee = ep._body_of_pb.tolist().index(JOINT_INDEX["LKneePitch"])
        elbow = ep._body_of_pb.tolist().index(JOINT_INDEX["LElbowRoll"])
        _stand(ep, 100)
        assert ep.servos.warmth_k[knee] > 1.0
        assert ep.servos.warmth_k[elbow] < 0.5 * ep.servos.warmth_k[knee]


def test_an_actuation_offset_moves_the_joint_while_its_sensor_reads_the_command():
    world = replace(NO_UNCERTAINTY, actuation_offset_std_rad=0.03, robot_seed=4)
    # Held in the air and without servo compliance: nothing but the offset between command and joint.
    with SimNaoEndpoint(uncertainty=world, compliance_rad_at_max_effort=0.0) as ep:
        ep.hold_torso((0.0, 0.0, 0.8), (0.0, 0.0, 0.0))
        _stand(ep, 40)
        true = ep.true_joint_positions_rad()
        sensed = ep.read_sensors().joint_positions_rad
        command = ep.last_command_rad()
        offsets = ep.robot.actuation_offset_rad
        moved = 0
        for name in CALIBRATED_JOINTS:
            j = JOINT_INDEX[name]
            # The servo holds command + offset (a hanging leg's weight costs a few mrad more).
            assert true[j] - command[j] == pytest.approx(offsets[j], abs=max(0.004, 0.2 * abs(offsets[j])))
            # Its encoder is calibrated with it: it reads the joint minus the offset.
            assert sensed[j] == pytest.approx(true[j] - offsets[j], abs=1e-9)
            assert sensed[j] == pytest.approx(command[j], abs=0.01)
            moved += abs(offsets[j]) > 0.01
        assert moved >= 3
        assert np.all(offsets[[JOINT_INDEX[n] for n in ("LKneePitch", "HeadYaw")]] == 0.0)


@pytest.mark.parametrize("level", [SERVO_UNCERTAINTY, STANCE_SAG_UNCERTAINTY], ids=["servo", "stance_sag"])
def test_per_robot_draws_are_identical_across_episodes_of_one_robot(level):
    world = replace(level, robot_seed=7)
    with SimNaoEndpoint(seed=1, uncertainty=world) as a:
        robot_a, episode_a, drive_a = a.robot, a.servo_episode, a.servos.max_force.copy()
        a.reset(seed=2)
        robot_b, episode_b = a.robot, a.servo_episode
    with SimNaoEndpoint(seed=3, uncertainty=replace(world, robot_seed=8)) as other:
        robot_c = other.robot
    assert np.array_equal(robot_a.actuation_offset_rad, robot_b.actuation_offset_rad)
    assert robot_a.torso_com_shift_m == robot_b.torso_com_shift_m
    assert robot_a.side_strength == robot_b.side_strength
    assert episode_a != episode_b  # warmth, battery, carpet: per episode
    assert not np.array_equal(robot_a.actuation_offset_rad, robot_c.actuation_offset_rad)
    assert np.all(drive_a > 0.0)


def test_the_push_world_is_a_named_level_without_servo_sources():
    pushes = resolve_uncertainty("pushes")
    assert pushes is PUSH_UNCERTAINTY and not pushes.has_servo_model
    assert pushes.push_mean_interval_s == 4.0 and pushes.push_impulse_ns == 1.4
    assert resolve_uncertainty("default") is SERVO_UNCERTAINTY and SERVO_UNCERTAINTY.has_servo_model
    assert SERVO_UNCERTAINTY.push_mean_interval_s == 0.0
    custom = resolve_uncertainty({"level": "servo", "robot_seed": 3})
    assert custom.robot_seed == 3 and isinstance(custom.robot_seed, int)
    with pytest.raises(ValueError, match="battery_factor_min"):
        replace(SERVO_UNCERTAINTY, battery_factor_min=0.1)


def test_stance_sag_is_a_named_level_that_changes_only_its_calibrated_magnitudes():
    level = resolve_uncertainty("stance_sag")
    assert level is STANCE_SAG_UNCERTAINTY and level.has_servo_model
    assert resolve_uncertainty("default") is SERVO_UNCERTAINTY  # its checks do not all pass: not the default
    changed = {k for k, v in level.to_dict().items() if SERVO_UNCERTAINTY.to_dict()[k] != v}
    assert changed == {"actuation_offset_std_rad", "initial_warmth_max_k", "carpet_stiffness_min_npm",
                       "carpet_stiffness_max_npm", "carpet_damping_ratio", "heating_rise_at_max_effort_k",
                       "effort_loss_per_k"}
    assert level.push_mean_interval_s == 0.0 and level.effort_loss_per_k == 0.0


def test_a_warm_stance_sag_robot_keeps_its_effort_caps_and_sags_where_the_servo_world_caps_it():
    caps, compliance = {}, {}
    for name, level in (("servo", SERVO_UNCERTAINTY), ("stance_sag", STANCE_SAG_UNCERTAINTY)):
        with SimNaoEndpoint(seed=0, uncertainty=level) as ep:
            ep.servos.warmth_k[:] = 0.0
            cold_caps = ep.servos.effort_caps_nm().copy()
            ep.servos.warmth_k[:] = 40.0
            caps[name] = ep.servos.effort_caps_nm() / np.where(cold_caps > 0, cold_caps, 1.0)
            compliance[name] = float(np.max(ep.servos.compliance_rad()))
    # No thermal current limit on stance_sag: the warm robot keeps its caps; servo loses 16 %.
    assert np.allclose(caps["stance_sag"][caps["stance_sag"] > 0], 1.0)
    assert np.all(caps["servo"][caps["servo"] > 0] < 0.9)
    # ... while its stiffness falls as in servo: 40 K costs 60 % of it (2.5 x the sag).
    assert compliance["stance_sag"] == pytest.approx(0.08 / (1.0 - 0.015 * 40.0))


def _standing_torso_height_m(level, seed: int) -> float:
    with SimNaoEndpoint(seed=seed, uncertainty=level) as ep:
        _stand(ep, 25)
        return float(ep.torso_pose()[0][2])


def test_the_stance_sag_carpet_gives_under_the_robot():
    # 6-12 kN/m against servo's 30-100 kN/m (per contact point in PyBullet): about a millimetre of
    # sink standing, several times servo's.
    rigid = replace(STANCE_SAG_UNCERTAINTY, carpet_stiffness_min_npm=0.0, carpet_stiffness_max_npm=0.0)
    sink = _standing_torso_height_m(rigid, 3) - _standing_torso_height_m(STANCE_SAG_UNCERTAINTY, 3)
    servo_sink = _standing_torso_height_m(rigid, 3) - _standing_torso_height_m(
        replace(STANCE_SAG_UNCERTAINTY, carpet_stiffness_min_npm=3.0e4, carpet_stiffness_max_npm=1.0e5,
                carpet_damping_ratio=1.0), 3)
    assert 0.0004 < sink < 0.005
    assert sink > 2.0 * servo_sink


def test_softer_roll_servos_sag_more_at_the_same_load_and_only_the_rolls_do():
    sags = {}
    for factor in (1.0, 4.0):
        world = replace(NO_UNCERTAINTY, stiffness_loss_per_k=0.015, roll_compliance_factor=factor)
        with SimNaoEndpoint(uncertainty=world) as ep:
            assert ep.uncertainty.has_servo_model
            load = 0.5 * ep.servos.max_force  # half of every servo's effort, held
            for _ in range(200):
                ep.servos.update(load)
            sags[factor] = ep.servos.sag_rad.copy()
            names = [BODY_JOINT_NAMES[b] for b in ep._body_of_pb]
    roll = np.array([n.endswith(("HipRoll", "AnkleRoll")) for n in names])
    knee = np.array([n.endswith("KneePitch") for n in names])
    assert np.allclose(sags[4.0][roll], 4.0 * sags[1.0][roll]) and np.all(np.abs(sags[1.0][roll]) > 0.01)
    assert np.allclose(sags[4.0][knee], sags[1.0][knee], rtol=0, atol=1e-6)  # (the settling left ~1e-9)
    with pytest.raises(ValueError, match="roll_compliance_factor"):
        replace(NO_UNCERTAINTY, roll_compliance_factor=0.0)


def test_very_soft_roll_servos_tip_the_open_loop_sideways_at_the_start():
    # The frontal-plane map of the README: at 9 x the rated compliance the robot cannot even start
    # walking (it goes over sideways in its first steps); as rated it walks on.
    from robot_side.walk.cycle import default_cycle_path, load_cycle
    from sim_bridge.episodes import make_controller, run_episode

    cycle = load_cycle(default_cycle_path())
    ends = {}
    for factor in (1.0, 9.0):
        world = replace(STANCE_SAG_UNCERTAINTY, robot_seed=1, stiffness_loss_per_k=0.0, roll_compliance_factor=factor)
        last = []
        res = run_episode(make_controller("openloop", cycle=cycle), seed=0, uncertainty=world, max_seconds=4.0,
                          observer=lambda tick, frame, command, truth: last.append(truth.base_rpy_rad[:2]))
        ends[factor] = (res.fell, last[-1])
    assert not ends[1.0][0]
    fell, (roll, pitch) = ends[9.0]
    assert fell and abs(roll) > abs(pitch) and abs(roll) > 0.6
