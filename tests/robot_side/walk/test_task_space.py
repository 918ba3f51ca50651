"""Leg FK / simplified IK (eqs. 4.3-4.8) round trips and the task-space correction mapping."""

import itertools

import numpy as np
import pybullet as p
import pytest

from robot_side.nao_model.body import BODY_JOINT_NAMES, JOINT_INDEX
from robot_side.endpoints.standin import standing_posture
from robot_side.mc.reuse import EveryNthTick, ReuseContext
from robot_side.walk.controller import space_mapping
from robot_side.walk.task_space import (
    LEG_JOINTS,
    feet_positions,
    foot_rotation,
    leg_fk,
    leg_ik,
    leg_indices,
    leg_reachable,
    task_space_command,
)


def _workspace():
    grid = itertools.product(np.linspace(-0.08, 0.08, 9), np.linspace(-0.07, 0.07, 8), np.linspace(-0.202, -0.11, 10))
    return [np.array(g) for g in grid if leg_reachable(np.array(g))]


def test_fk_of_ik_is_the_position_over_the_workspace():
    points = _workspace()
    assert len(points) > 500
    worst = max(float(np.abs(leg_fk(leg_ik(pt, strict=True)) - pt).max()) for pt in points)
    assert worst < 1e-12
    # The IK keeps the foot parallel to the ground (eqs. 4.7, 4.8).
    for pt in points[::37]:
        np.testing.assert_allclose(foot_rotation(leg_ik(pt)), np.eye(3), atol=1e-12)


def test_ik_of_fk_is_the_joints_for_flat_feet():
    rng = np.random.default_rng(0)
    for _ in range(300):
        hr, hp, kp = rng.uniform(-0.3, 0.3), rng.uniform(-1.0, 0.3), rng.uniform(0.02, 2.0)
        q = np.array([hr, hp, kp, -(hp + kp), -hr])
        np.testing.assert_allclose(leg_ik(leg_fk(q)), q, atol=1e-9)


def test_naoqi_signs():
    crouch = leg_ik(np.array([0.0, 0.0, -0.18]))
    hr, hp, kp, ap, ar = crouch
    assert kp > 0 and hp < 0 and ap < 0 and hr == pytest.approx(0.0)  # NAOqi's crouch
    assert leg_ik(np.array([0.0, 0.02, -0.18]))[0] > 0  # foot outward (+y): HipRoll > 0
    assert leg_fk(np.array([0.0, -0.3, 0.0, 0.3, 0.0]))[0] > 0  # HipPitch < 0: foot forward
    assert np.linalg.norm(leg_fk(np.zeros(5))) == pytest.approx(0.2029)
    with pytest.raises(ValueError, match="reach"):
        leg_ik(np.array([0.0, 0.0, -0.3]), strict=True)


def test_fk_matches_the_urdf_in_pybullet(tmp_path):
    from robot_side.nao_model.urdf import write_urdf

    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(write_urdf(tmp_path)), useFixedBase=True, physicsClientId=cid)
        joints = {p.getJointInfo(body, i, physicsClientId=cid)[1].decode(): i
                  for i in range(p.getNumJoints(body, physicsClientId=cid))}
        links = {p.getJointInfo(body, i, physicsClientId=cid)[12].decode(): i
                 for i in range(p.getNumJoints(body, physicsClientId=cid))}
        rng = np.random.default_rng(5)
        for _ in range(10):
            for side, pelvis, ankle in (("L", "LPelvis", "l_ankle"), ("R", "RPelvis", "r_ankle")):
                q = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-1.0, 0.3), rng.uniform(0.0, 1.8),
                              rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3)])
                for name, v in zip(LEG_JOINTS, q):
                    p.resetJointState(body, joints[side + name], float(v), physicsClientId=cid)
                p.resetJointState(body, joints[side + "HipYawPitch"], 0.0, physicsClientId=cid)
                hip = p.getLinkState(body, links[pelvis], computeForwardKinematics=True, physicsClientId=cid)
                ank = p.getLinkState(body, links[ankle], computeForwardKinematics=True, physicsClientId=cid)
                r_hip = np.array(p.getMatrixFromQuaternion(hip[5])).reshape(3, 3)
                rel = r_hip.T @ (np.array(ank[4]) - np.array(hip[4]))
                np.testing.assert_allclose(leg_fk(q), rel, atol=1e-6)
                r_foot = r_hip.T @ np.array(p.getMatrixFromQuaternion(ank[5])).reshape(3, 3)
                np.testing.assert_allclose(foot_rotation(q), r_foot, atol=1e-6)
    finally:
        p.disconnect(cid)


def _crouch_command():
    q = np.zeros(len(BODY_JOINT_NAMES))
    q[JOINT_INDEX["LShoulderPitch"]] = 1.4
    for side, y in (("L", 0.005), ("R", -0.005)):
        q[list(leg_indices(side))] = leg_ik(np.array([0.01, y, -0.185]))
    return q


def test_task_space_mapping_moves_each_foot_by_its_offset_only():
    q = _crouch_command()
    left, right = feet_positions(q)
    offsets = np.array([0.01, -0.005, -0.02, 0.004])
    out = task_space_command(q, offsets)
    l2, r2 = feet_positions(out)
    np.testing.assert_allclose(l2 - left, [0.01, -0.005, 0.0], atol=1e-12)
    np.testing.assert_allclose(r2 - right, [-0.02, 0.004, 0.0], atol=1e-12)
    legs = list(leg_indices("L")) + list(leg_indices("R"))
    others = [i for i in range(len(q)) if i not in legs]
    np.testing.assert_array_equal(out[others], q[others])
    for side in "LR":
        np.testing.assert_allclose(foot_rotation(out[list(leg_indices(side))]), np.eye(3), atol=1e-12)
    np.testing.assert_allclose(task_space_command(q, np.zeros(4)), q, atol=1e-12)


def test_zero_offset_keeps_a_command_whose_feet_are_not_flat():
    q = np.array(standing_posture(), dtype=float)
    q[JOINT_INDEX["LAnklePitch"]] += 0.05
    q[JOINT_INDEX["RAnkleRoll"]] -= 0.03
    np.testing.assert_allclose(task_space_command(q, np.zeros(4)), q, atol=1e-12)


def test_task_space_correction_mirrors_joint_space_shape():
    q = _crouch_command()
    for space in ("task", "joint"):
        reuse = EveryNthTick(space_mapping(space), 2)
        result = reuse.reuse(ReuseContext(tick=4), q, np.array([0.01, 0.0, 0.0, 0.0]))
        assert result.action.shape == (26,) and result.applied and np.any(result.action != q)
        result = reuse.reuse(ReuseContext(tick=5), q, np.array([0.01, 0.0, 0.0, 0.0]))
        assert not result.applied and np.array_equal(result.action, q)
    np.testing.assert_array_equal(space_mapping("task").reuse(ReuseContext(), q, None).action, q)
    with pytest.raises(ValueError):
        space_mapping("polar")
