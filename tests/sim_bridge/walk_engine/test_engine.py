import numpy as np
import pytest

from robot_side.nao_model.body import JOINT_INDEX
from sim_bridge.walk_engine.engine import EngineParams, ZmpWalkEngine
from sim_bridge.walk_engine.footsteps import FootstepPlan, GaitParams
from sim_bridge.walk_engine.leg_ik import leg_fk, leg_ik
from sim_bridge.walk_engine.lipm_preview import LipmPreviewController, preview_gains


def test_preview_control_tracks_a_walking_zmp_reference():
    dt, zc = 0.02, 0.28
    gains = preview_gains(dt_s=dt, com_height_m=zc, preview_steps=80)
    plan = FootstepPlan(GaitParams())
    ctrl = LipmPreviewController(gains, plan.zmp_ref(0))
    zmp, ref, com = [], [], []
    for k in range(800):
        com.append(ctrl.step(plan.zmp_ref(k), plan.zmp_window(k + 1, 80)))
        zmp.append(ctrl.zmp_m)
        ref.append(plan.zmp_ref(k + 1))
    zmp, ref, com = np.array(zmp), np.array(ref), np.array(com)
    err = np.linalg.norm(zmp - ref, axis=1)
    # The reference is smooth (cosine double-support transfers); the servo follows it closely.
    assert err.mean() < 0.004
    assert err.max() < 0.015
    # The COM is smooth: its accelerations stay physical (no jumps between samples).
    acc = np.diff(com, n=2, axis=0) / dt**2
    assert np.abs(acc).max() < 3.0
    # It sways between the feet, less than the feet are apart, and moves forward with the plan.
    assert 0.01 < com[:, 1].max() < 0.05 and -0.05 < com[:, 1].min() < -0.01
    assert com[-1, 0] == pytest.approx(ref[-1, 0], abs=0.03)


def test_leg_ik_inverts_the_leg_forward_kinematics():
    rng = np.random.default_rng(3)
    for side in "LR":
        for _ in range(50):
            q = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-1.2, 0.4), rng.uniform(0.05, 2.0),
                          rng.uniform(-1.0, 0.8), rng.uniform(-0.3, 0.3)])
            position, rotation = leg_fk(side, q)
            np.testing.assert_allclose(leg_ik(side, position, rotation), q, atol=1e-9)


def test_engine_is_periodic_with_a_52_tick_cycle():
    engine = ZmpWalkEngine(EngineParams())
    assert engine.cycle_ticks == 52
    commands = np.array([engine.step() for _ in range(engine.params.gait.walk_start_tick + 52 * 8)])
    a, b = commands[-104:-52], commands[-52:]
    assert np.abs(a - b).max() < 1e-6
    # The legs really move in a cycle (swing), the hip-yaw-pitch stays at 0.
    assert np.ptp(b[:, JOINT_INDEX["LKneePitch"]]) > 0.1
    assert np.all(b[:, JOINT_INDEX["LHipYawPitch"]] == 0.0)
    assert engine.phase(engine.params.gait.walk_start_tick + 53) == 1


def test_leg_ik_agrees_with_the_simulated_nao():
    import pybullet as p

    from sim_bridge.sim_endpoint import SimNaoEndpoint
    from sim_bridge.walk_engine.leg_ik import leg_indices

    engine = ZmpWalkEngine(EngineParams())
    for _ in range(engine.params.gait.walk_start_tick + 8):  # right foot lifted, legs asymmetric
        q = engine.step()
    with SimNaoEndpoint(seed=0, uncertainty="none", initial_joint_positions_rad=q) as ep:
        # Set the joints exactly (no motors, no sag), then read PyBullet's own forward kinematics.
        ep.hold_torso((0.0, 0.0, 0.6), (0.0, 0.0, 0.0))
        for name, j in ep.joint_index.items():
            p.resetJointState(ep.robot_id, j, float(q[JOINT_INDEX[name]]), physicsClientId=ep.client_id)
        torso_pos, torso_quat = ep.torso_pose()
        r_torso = np.array(p.getMatrixFromQuaternion(torso_quat)).reshape(3, 3)
        for side, sole in (("L", "l_sole"), ("R", "r_sole")):
            pos, quat = ep.link_pose(sole)
            sole_in_torso = r_torso.T @ (pos - torso_pos)
            rot_in_torso = r_torso.T @ np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
            fk_pos, fk_rot = leg_fk(side, q[leg_indices(side)])
            np.testing.assert_allclose(sole_in_torso, fk_pos, atol=1e-6)
            np.testing.assert_allclose(rot_in_torso, fk_rot, atol=1e-6)
            np.testing.assert_allclose(leg_ik(side, sole_in_torso, rot_in_torso), q[leg_indices(side)], atol=1e-5)
        # The swing (right) sole is above and ahead of where it started, the left is not.
        assert leg_fk("R", q[leg_indices("R")])[0][2] > leg_fk("L", q[leg_indices("L")])[0][2] + 0.005


def test_a_gait_outside_its_ranges_is_one_config_error_naming_the_key():
    from robot_side.common.validation import ConfigError

    with pytest.raises(ConfigError, match=r"^GaitParams: period_s = 0.0: allowed range is 0.0 \(excluded\) \.\. inf"):
        GaitParams(period_s=0.0)
    with pytest.raises(ConfigError, match=r"^GaitParams: stand_ticks = -1: allowed range is 0 \.\. inf"):
        GaitParams(stand_ticks=-1)
    with pytest.raises(ConfigError, match=r"^GaitParams: double_support_ticks = 0: allowed range is 1 \.\. inf"):
        GaitParams(double_support_ticks=0)
    with pytest.raises(ConfigError, match=r"double_support_ticks = 26: must be fewer than step_ticks \(26\)"):
        GaitParams(double_support_ticks=26)
    assert GaitParams(step_ticks=8, double_support_ticks=7).cycle_ticks == 16
